// Generated from the arm description by `arm5 firmware-config`; do not edit.
// Source: arm5 (arm5.toml)
// Pulse widths in timer ticks of 0.5 us; speeds in ticks/s and Q8 ticks per 20 ms.
#ifndef ARM5_CONFIG_H
#define ARM5_CONFIG_H

#define ARM5_N_JOINTS 5
#define ARM5_BAUD 115200UL
#define ARM5_WATCHDOG_MS 250UL
#define ARM5_WATCHDOG_RELEASE 0  // watchdog_action = "hold"
#define ARM5_PERIOD_MS 20u

//   pin, timer, channel, min_ticks, max_ticks, max_step_q8, max_speed
#define ARM5_JOINTS_INIT { \
  /* joint1: D2 = OC3B, 0..180 deg, 500..2500 us */ \
  {2, 3, 'B', 1000u, 5000u, 39113UL, 7639u}, \
  /* joint2: D3 = OC3C, 0..180 deg, 500..2500 us */ \
  {3, 3, 'C', 1000u, 5000u, 39113UL, 7639u}, \
  /* joint3: D5 = OC3A, -90..90 deg, 500..2500 us */ \
  {5, 3, 'A', 1000u, 5000u, 39113UL, 7639u}, \
  /* joint4: D6 = OC4A, -90..90 deg, 500..2500 us */ \
  {6, 4, 'A', 1000u, 5000u, 39113UL, 7639u}, \
  /* joint5: D7 = OC4B, 0..180 deg, 500..2500 us */ \
  {7, 4, 'B', 1000u, 5000u, 39113UL, 7639u}, \
}

#endif
