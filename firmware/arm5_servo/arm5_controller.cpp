// State machine of the arm5 servo controller (see arm5_controller.h and docs/protocol.md).
#include "arm5_controller.h"

const Arm5JointConfig arm5_joints[ARM5_N_JOINTS] = ARM5_JOINTS_INIT;

static void put16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); }
static void put32(uint8_t *p, uint32_t v) {
  for (uint8_t k = 0; k < 4; ++k) p[k] = (uint8_t)(v >> (8 * k));
}
static uint16_t get16(const uint8_t *p) { return (uint16_t)(p[0] | ((uint16_t)p[1] << 8)); }

static void reply(Arm5Controller *c, uint8_t seq, uint8_t cmd, const uint8_t *data, size_t len,
                  uint8_t cache) {
  uint8_t out[ARM5_MAX_ENCODED + 1];
  size_t n = arm5_frame_build(seq, cmd, data, len, out);
  if (cache) {
    for (size_t i = 0; i < n; ++i) c->last_reply[i] = out[i];
    c->last_reply_len = (uint8_t)n;
  }
  c->hal.send(out, n);
}

static void nak(Arm5Controller *c, uint8_t seq, uint8_t cmd, uint8_t code, uint8_t detail,
                uint8_t cache) {
  uint8_t d[3] = {cmd, code, detail};
  c->last_error = code;
  reply(c, seq, ARM5_NAK, d, 3, cache);
}

static void outputs_off(Arm5Controller *c, uint8_t immediate) {
  c->hal.outputs(0, immediate);
  c->flags &= (uint8_t)~ARM5_FLAG_OUTPUTS_ON;
}

static void write_pulses(Arm5Controller *c) {
  for (uint8_t j = 0; j < ARM5_N_JOINTS; ++j) c->hal.pulse(j, (uint16_t)((c->pos[j] + 128) >> 8));
}

static void hold(Arm5Controller *c) {
  for (uint8_t j = 0; j < ARM5_N_JOINTS; ++j) c->target[j] = c->pos[j];
  c->flags &= (uint8_t)~(ARM5_FLAG_MOVING | ARM5_FLAG_STREAMING);
}

void arm5_init(Arm5Controller *c, const Arm5Hal *hal) {
  uint8_t *p = (uint8_t *)c;
  for (size_t i = 0; i < sizeof(*c); ++i) p[i] = 0;
  c->hal = *hal;
  c->state = ARM5_STATE_DISABLED;
  c->watchdog_release = ARM5_WATCHDOG_RELEASE;
  c->watchdog_ms = ARM5_WATCHDOG_MS;
  outputs_off(c, 1);
}

uint16_t arm5_pulse_ticks(const Arm5Controller *c, uint8_t joint) {
  if (!(c->flags & ARM5_FLAG_OUTPUTS_ON) || joint >= ARM5_N_JOINTS) return 0;
  return (uint16_t)((c->pos[joint] + 128) >> 8);
}

// Checks the state and every pulse of a MOVE/STREAM payload; 0 when it may be applied.
static uint8_t check_pose(Arm5Controller *c, const uint8_t *ticks, uint8_t *bad_joint) {
  if (c->state == ARM5_STATE_ESTOP) return ARM5_ERR_ESTOPPED;
  if (c->state == ARM5_STATE_DISABLED) return ARM5_ERR_NOT_ENABLED;
  for (uint8_t j = 0; j < ARM5_N_JOINTS; ++j) {
    uint16_t t = get16(ticks + 2 * j);
    if (t < arm5_joints[j].min_ticks || t > arm5_joints[j].max_ticks) {
      *bad_joint = j;
      return ARM5_ERR_OUT_OF_RANGE;
    }
  }
  return ARM5_ERR_NONE;
}

// Starts a ramp to the pose in ticks, reaching it after duration_ms (or later, if that
// would exceed a joint's speed limit). The first pose after enabling is applied at once:
// the servos report no position, so there is nothing to ramp from.
static void start_move(Arm5Controller *c, const uint8_t *ticks, uint16_t duration_ms) {
  uint32_t periods = ((uint32_t)duration_ms + ARM5_PERIOD_MS - 1) / ARM5_PERIOD_MS;
  if (periods == 0) periods = 1;
  if (!(c->flags & ARM5_FLAG_POSE_KNOWN)) {
    for (uint8_t j = 0; j < ARM5_N_JOINTS; ++j) {
      c->pos[j] = c->target[j] = (int32_t)get16(ticks + 2 * j) << 8;
      c->step[j] = 0;
    }
    c->flags |= ARM5_FLAG_POSE_KNOWN;
  } else {
    for (uint8_t j = 0; j < ARM5_N_JOINTS; ++j) {
      c->target[j] = (int32_t)get16(ticks + 2 * j) << 8;
      int32_t dist = c->target[j] - c->pos[j];
      if (dist < 0) dist = -dist;
      int32_t step = (int32_t)(((uint32_t)dist + periods - 1) / periods);
      if (step > (int32_t)arm5_joints[j].max_step_q8) step = (int32_t)arm5_joints[j].max_step_q8;
      if (step < 1) step = 1;
      c->step[j] = step;
    }
    c->flags |= ARM5_FLAG_MOVING;
  }
  if (!(c->flags & ARM5_FLAG_OUTPUTS_ON)) {
    write_pulses(c);
    c->hal.outputs(1, 0);
    c->flags |= ARM5_FLAG_OUTPUTS_ON;
  }
  c->state = ARM5_STATE_ACTIVE;
}

static void status_reply(Arm5Controller *c, uint8_t seq) {
  uint8_t d[4 + 2 * ARM5_N_JOINTS + 38];
  uint8_t *p = d;
  *p++ = c->state;
  *p++ = c->flags;
  *p++ = c->last_error;
  *p++ = ARM5_N_JOINTS;
  for (uint8_t j = 0; j < ARM5_N_JOINTS; ++j, p += 2) put16(p, arm5_pulse_ticks(c, j));
  put32(p, c->count.rx_frames); p += 4;
  put16(p, c->count.crc_errors); p += 2;
  put16(p, c->count.length_errors); p += 2;
  put16(p, c->count.framing_errors); p += 2;
  put16(p, c->count.unknown_commands); p += 2;
  put16(p, c->count.range_errors); p += 2;
  put16(p, c->count.state_errors); p += 2;
  put16(p, c->count.duplicates); p += 2;
  put32(p, c->count.stream_setpoints); p += 4;
  put16(p, c->count.stream_gaps); p += 2;
  put16(p, c->count.watchdog_trips); p += 2;
  put16(p, c->stream_index); p += 2;
  put32(p, c->hal.millis()); p += 4;
  put32(p, c->hal.micros()); p += 4;
  reply(c, seq, ARM5_CMD_STATUS | ARM5_REPLY, d, (size_t)(p - d), 1);
}

static void hello_reply(Arm5Controller *c, uint8_t seq) {
  uint8_t d[13 + 6 * ARM5_N_JOINTS];
  uint8_t *p = d;
  *p++ = ARM5_PROTOCOL_VERSION;
  *p++ = ARM5_N_JOINTS;
  *p++ = ARM5_FW_MAJOR;
  *p++ = ARM5_FW_MINOR;
  put16(p, ARM5_WATCHDOG_MS); p += 2;
  *p++ = ARM5_WATCHDOG_RELEASE;
  put32(p, ARM5_BAUD); p += 4;
  put16(p, ARM5_PERIOD_MS * 1000u); p += 2;
  for (uint8_t j = 0; j < ARM5_N_JOINTS; ++j) {
    put16(p, arm5_joints[j].min_ticks); p += 2;
    put16(p, arm5_joints[j].max_ticks); p += 2;
    put16(p, arm5_joints[j].max_speed); p += 2;
  }
  reply(c, seq, ARM5_CMD_HELLO | ARM5_REPLY, d, (size_t)(p - d), 0);
}

static void handle(Arm5Controller *c, uint8_t seq, uint8_t cmd, const uint8_t *data, size_t len) {
  uint8_t ack[1];
  uint8_t bad = 0;
  uint8_t err;
  switch (cmd) {
    case ARM5_CMD_HELLO:
      if (len != 1) break;
      c->have_last = 0;  // a new conversation: forget the retry cache
      hello_reply(c, seq);
      return;
    case ARM5_CMD_STATUS:
      if (len != 0) break;
      status_reply(c, seq);
      return;
    case ARM5_CMD_ENABLE:
      if (len != 0) break;
      if (c->state == ARM5_STATE_DISABLED || c->state == ARM5_STATE_ESTOP) {
        c->state = ARM5_STATE_ARMED;
        c->flags &= (uint8_t)~(ARM5_FLAG_POSE_KNOWN | ARM5_FLAG_WATCHDOG);
      }
      ack[0] = c->state;
      reply(c, seq, cmd | ARM5_REPLY, ack, 1, 1);
      return;
    case ARM5_CMD_DISABLE:
      if (len != 0) break;
      outputs_off(c, 0);
      hold(c);
      if (c->state != ARM5_STATE_ESTOP) c->state = ARM5_STATE_DISABLED;
      c->flags &= (uint8_t)~ARM5_FLAG_POSE_KNOWN;
      ack[0] = c->state;
      reply(c, seq, cmd | ARM5_REPLY, ack, 1, 1);
      return;
    case ARM5_CMD_ESTOP:
      if (len != 0) break;
      outputs_off(c, 1);
      hold(c);
      c->state = ARM5_STATE_ESTOP;
      c->flags &= (uint8_t)~ARM5_FLAG_POSE_KNOWN;
      ack[0] = c->state;
      reply(c, seq, cmd | ARM5_REPLY, ack, 1, 1);
      return;
    case ARM5_CMD_STOP:
      // data[0] = 1: halt where the ramp is now; 0: finish the ramp to the last target.
      // Either way the stream ends (and with it the watchdog).
      if (len != 1) break;
      if (data[0]) hold(c);
      else c->flags &= (uint8_t)~ARM5_FLAG_STREAMING;
      ack[0] = c->state;
      reply(c, seq, cmd | ARM5_REPLY, ack, 1, 1);
      return;
    case ARM5_CMD_MOVE:
      if (len != 2 + 2 * ARM5_N_JOINTS) break;
      err = check_pose(c, data + 2, &bad);
      if (err) goto refuse;
      c->flags &= (uint8_t)~ARM5_FLAG_STREAMING;
      start_move(c, data + 2, get16(data));
      ack[0] = c->state;
      reply(c, seq, cmd | ARM5_REPLY, ack, 1, 1);
      return;
    case ARM5_CMD_STREAM: {
      if (len != 4 + 2 * ARM5_N_JOINTS) break;
      err = check_pose(c, data + 4, &bad);
      if (err) goto refuse;
      uint16_t index = get16(data);
      if ((c->flags & ARM5_FLAG_STREAMING) && index != (uint16_t)(c->stream_index + 1)) {
        c->count.stream_gaps++;
      }
      c->stream_index = index;
      c->count.stream_setpoints++;
      c->last_stream_ms = c->hal.millis();
      c->flags = (uint8_t)((c->flags | ARM5_FLAG_STREAMING) & ~ARM5_FLAG_WATCHDOG);
      start_move(c, data + 4, get16(data + 2));
      ack[0] = c->state;
      reply(c, seq, cmd | ARM5_REPLY, ack, 1, 1);
      return;
    }
    default:
      c->count.unknown_commands++;
      nak(c, seq, cmd, ARM5_ERR_UNKNOWN_COMMAND, 0, 1);
      return;
  }
  // a known command with the wrong payload length
  c->count.length_errors++;
  nak(c, seq, cmd, ARM5_ERR_BAD_LENGTH, (uint8_t)len, 1);
  return;
refuse:
  if (err == ARM5_ERR_OUT_OF_RANGE) c->count.range_errors++; else c->count.state_errors++;
  nak(c, seq, cmd, err, bad, 1);
}

static void frame_end(Arm5Controller *c) {
  uint8_t raw[ARM5_MAX_ENCODED];
  if (c->rx_overflow) {
    c->count.length_errors++;
    nak(c, 0, 0, ARM5_ERR_OVERSIZE, 0, 0);
    return;
  }
  if (c->rx_len == 0) return;  // empty frame: a resynchronisation delimiter, not an error
  int n = arm5_cobs_decode(c->rx, c->rx_len, raw);
  if (n < 0) {
    c->count.framing_errors++;
    nak(c, 0, 0, ARM5_ERR_BAD_FRAME, 0, 0);
    return;
  }
  if (n < 4) {
    c->count.length_errors++;
    nak(c, n > 0 ? raw[0] : 0, 0, ARM5_ERR_BAD_LENGTH, (uint8_t)n, 0);
    return;
  }
  if (n > ARM5_MAX_FRAME) {
    c->count.length_errors++;
    nak(c, raw[0], 0, ARM5_ERR_OVERSIZE, 0, 0);
    return;
  }
  uint16_t crc = arm5_crc16(raw, (size_t)n - 2, 0xFFFF);
  if (get16(raw + n - 2) != crc) {
    c->count.crc_errors++;
    nak(c, raw[0], 0, ARM5_ERR_BAD_CRC, 0, 0);
    return;
  }
  c->count.rx_frames++;
  uint8_t seq = raw[0], cmd = raw[1];
  if (c->have_last && seq == c->last_seq && crc == c->last_crc && cmd != ARM5_CMD_STATUS &&
      cmd != ARM5_CMD_HELLO) {
    c->count.duplicates++;
    c->hal.send(c->last_reply, c->last_reply_len);
    return;
  }
  handle(c, seq, cmd, raw + 2, (size_t)n - 4);
  if (cmd != ARM5_CMD_STATUS && cmd != ARM5_CMD_HELLO) {
    c->have_last = 1;
    c->last_seq = seq;
    c->last_crc = crc;
  }
}

void arm5_feed(Arm5Controller *c, uint8_t byte) {
  if (byte == 0) {
    frame_end(c);
    c->rx_len = 0;
    c->rx_overflow = 0;
    return;
  }
  if (c->rx_len < sizeof(c->rx)) c->rx[c->rx_len++] = byte;
  else c->rx_overflow = 1;
}

void arm5_tick(Arm5Controller *c) {
  if ((c->flags & ARM5_FLAG_STREAMING) &&
      (uint32_t)(c->hal.millis() - c->last_stream_ms) > c->watchdog_ms) {
    c->count.watchdog_trips++;
    hold(c);
    c->flags |= ARM5_FLAG_WATCHDOG;
    if (c->watchdog_release) {
      outputs_off(c, 0);
      c->state = ARM5_STATE_ARMED;
    }
  }
  if (!(c->flags & ARM5_FLAG_MOVING)) return;
  uint8_t moving = 0;
  for (uint8_t j = 0; j < ARM5_N_JOINTS; ++j) {
    int32_t d = c->target[j] - c->pos[j];
    if (d > c->step[j]) d = c->step[j];
    else if (d < -c->step[j]) d = -c->step[j];
    c->pos[j] += d;
    if (c->pos[j] != c->target[j]) moving = 1;
  }
  if (!moving) c->flags &= (uint8_t)~ARM5_FLAG_MOVING;
  if (c->flags & ARM5_FLAG_OUTPUTS_ON) write_pulses(c);
}
