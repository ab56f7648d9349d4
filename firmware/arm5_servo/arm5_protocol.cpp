// CRC-16, COBS and frame building of the arm5 wire format (see arm5_protocol.h).
#include "arm5_protocol.h"

uint16_t arm5_crc16(const uint8_t *data, size_t len, uint16_t crc) {
  for (size_t i = 0; i < len; ++i) {
    crc ^= (uint16_t)data[i] << 8;
    for (uint8_t b = 0; b < 8; ++b) {
      crc = (crc & 0x8000) ? (uint16_t)((crc << 1) ^ 0x1021) : (uint16_t)(crc << 1);
    }
  }
  return crc;
}

size_t arm5_cobs_encode(const uint8_t *src, size_t len, uint8_t *dst) {
  size_t code_at = 0, out = 1;
  uint8_t code = 1;
  for (size_t i = 0; i < len; ++i) {
    if (src[i] == 0) {
      dst[code_at] = code;
      code_at = out++;
      code = 1;
    } else {
      dst[out++] = src[i];
      if (++code == 0xFF) {
        dst[code_at] = code;
        code_at = out++;
        code = 1;
      }
    }
  }
  dst[code_at] = code;
  return out;
}

int arm5_cobs_decode(const uint8_t *src, size_t len, uint8_t *dst) {
  size_t in = 0, out = 0;
  while (in < len) {
    uint8_t code = src[in++];
    if (code == 0 || in + code - 1 > len) return -1;
    for (uint8_t k = 1; k < code; ++k) {
      uint8_t c = src[in++];
      if (c == 0) return -1;
      dst[out++] = c;
    }
    if (code != 0xFF && in < len) dst[out++] = 0;
  }
  return (int)out;
}

size_t arm5_frame_build(uint8_t seq, uint8_t cmd, const uint8_t *data, size_t len, uint8_t *out) {
  uint8_t raw[ARM5_MAX_FRAME];
  if (len + 4 > ARM5_MAX_FRAME) return 0;
  raw[0] = seq;
  raw[1] = cmd;
  for (size_t i = 0; i < len; ++i) raw[2 + i] = data[i];
  uint16_t crc = arm5_crc16(raw, len + 2, 0xFFFF);
  raw[len + 2] = (uint8_t)(crc & 0xFF);
  raw[len + 3] = (uint8_t)(crc >> 8);
  size_t n = arm5_cobs_encode(raw, len + 4, out);
  out[n++] = 0;
  return n;
}
