/* Stand-in for Sensoray's lib826_64.so with the signatures of 826api.h, for the driver tests: it records every
 * call, keeps the DAC setpoints (run and safe mode), plays back counter values the test sets, and emulates the
 * safe-mode write protection, the watchdog's safe mode and quadrature-error snapshots. */
#include "standin.h"

#define NB 16
static int boards_present = 1; /* bit mask returned by S826_SystemOpen */
static int is_open = 0;
static unsigned dac_run[8], dac_safe[8], range_run[8], range_safe[8];
static int counts[6];
static unsigned mode[6], running[6];
static int quaderr[6];
static unsigned wren = 0, wd_enabled = 0, wd_config = 0, wd_timer0 = 0, saf = 0;
static unsigned kicks = 0;

STANDIN_CONTROL(fake826)
void fake826_reset(int boards) {
    boards_present = boards; is_open = 0; wren = wd_enabled = wd_config = wd_timer0 = saf = kicks = 0;
    memset(dac_run, 0, sizeof dac_run); memset(dac_safe, 0, sizeof dac_safe);
    memset(counts, 0, sizeof counts); memset(mode, 0, sizeof mode); memset(running, 0, sizeof running);
    memset(quaderr, 0, sizeof quaderr);
    fail_countdown = -1; log_len = 0; log_buf[0] = 0;
}
void fake826_set_counts(unsigned chan, int value) { if (chan < 6) counts[chan] = value; }
void fake826_quaderr(unsigned chan) { if (chan < 6) quaderr[chan] = 1; }
void fake826_trip(void) { if (wd_enabled) saf = 1; }
unsigned fake826_dac(unsigned chan, unsigned safemode) { return chan < 8 ? (safemode ? dac_safe[chan] : dac_run[chan]) : 0; }
unsigned fake826_output(unsigned chan) { return chan < 8 ? (saf ? dac_safe[chan] : dac_run[chan]) : 0; }
unsigned fake826_watchdog(unsigned *config, unsigned *timer0) { *config = wd_config; *timer0 = wd_timer0; return wd_enabled; }
unsigned fake826_kicks(void) { return kicks; }
unsigned fake826_counter_mode(unsigned chan) { return chan < 6 ? mode[chan] : 0; }

#define CHECK(name, board)                                                   \
    do {                                                                     \
        int e_ = injected(name);                                             \
        if (e_) return e_;                                                   \
        if (!is_open) return -10; /* S826_ERR_BOARDCLOSED */                 \
        if ((board) >= NB || !(boards_present & (1 << (board)))) return -1; \
    } while (0)

int S826_SystemOpen(void) {
    record("S826_SystemOpen");
    int e = injected("S826_SystemOpen");
    if (e) return e;
    is_open = 1;
    return boards_present;
}
int S826_SystemClose(void) { record("S826_SystemClose"); is_open = 0; return 0; }
int S826_VersionRead(unsigned board, unsigned *api, unsigned *drv, unsigned *bd, unsigned *fpga) {
    record("S826_VersionRead %u", board);
    CHECK("S826_VersionRead", board);
    *api = 0x3030; *drv = 0x3030; *bd = 0x1; *fpga = 0x5;
    return 0;
}
int S826_SafeWrenWrite(unsigned board, unsigned enable) {
    record("S826_SafeWrenWrite %u %u", board, enable);
    CHECK("S826_SafeWrenWrite", board);
    if (enable == 2) wren = 1; else if (enable == 1) wren = 0; else return -2;
    return 0;
}
int S826_SafeControlRead(unsigned board, unsigned *settings) {
    record("S826_SafeControlRead %u", board);
    CHECK("S826_SafeControlRead", board);
    *settings = saf ? 2u : 0u;
    return 0;
}
int S826_SafeControlWrite(unsigned board, unsigned settings, unsigned m) {
    record("S826_SafeControlWrite %u %u %u", board, settings, m);
    CHECK("S826_SafeControlWrite", board);
    if (!wren) return -2; /* treated as write-protected like the other safe-mode registers (the stricter case) */
    if (settings & 2u) { if (m == 1) saf = 0; else if (m == 2 || m == 0) saf = 1; }
    return 0;
}
int S826_DacRangeWrite(unsigned board, unsigned chan, unsigned range, unsigned safemode) {
    record("S826_DacRangeWrite %u %u %u %u", board, chan, range, safemode);
    CHECK("S826_DacRangeWrite", board);
    if (chan >= 8 || range > 3) return -2;
    if (safemode) { if (!wren) return -2; range_safe[chan] = range; } else range_run[chan] = range;
    return 0;
}
int S826_DacDataWrite(unsigned board, unsigned chan, unsigned setpoint, unsigned safemode) {
    record("S826_DacDataWrite %u %u %u %u", board, chan, setpoint, safemode);
    CHECK("S826_DacDataWrite", board);
    if (chan >= 8 || setpoint > 0xFFFF) return -2;
    if (safemode) { if (!wren) return -2; dac_safe[chan] = setpoint; } else dac_run[chan] = setpoint;
    return 0;
}
int S826_CounterModeWrite(unsigned board, unsigned chan, unsigned m) {
    record("S826_CounterModeWrite %u %u %u", board, chan, m);
    CHECK("S826_CounterModeWrite", board);
    if (chan >= 6) return -2;
    mode[chan] = m;
    return 0;
}
int S826_CounterPreloadWrite(unsigned board, unsigned chan, unsigned reg, unsigned value) {
    record("S826_CounterPreloadWrite %u %u %u %u", board, chan, reg, value);
    CHECK("S826_CounterPreloadWrite", board);
    return chan < 6 && reg < 2 ? 0 : -2;
}
int S826_CounterSnapshotConfigWrite(unsigned board, unsigned chan, unsigned ctrl, unsigned m) {
    record("S826_CounterSnapshotConfigWrite %u %u %u %u", board, chan, ctrl, m);
    CHECK("S826_CounterSnapshotConfigWrite", board);
    return chan < 6 ? 0 : -2;
}
int S826_CounterStateWrite(unsigned board, unsigned chan, unsigned run) {
    record("S826_CounterStateWrite %u %u %u", board, chan, run);
    CHECK("S826_CounterStateWrite", board);
    if (chan >= 6) return -2;
    running[chan] = run;
    return 0;
}
int S826_CounterRead(unsigned board, unsigned chan, unsigned *value) {
    record("S826_CounterRead %u %u", board, chan);
    CHECK("S826_CounterRead", board);
    if (chan >= 6) return -2;
    *value = running[chan] ? (unsigned)counts[chan] : 0u;
    return 0;
}
int S826_CounterSnapshotRead(unsigned board, unsigned chan, unsigned *value, unsigned *tstamp, unsigned *reason,
                             unsigned tmax) {
    record("S826_CounterSnapshotRead %u %u %u", board, chan, tmax);
    CHECK("S826_CounterSnapshotRead", board);
    if (chan >= 6) return -2;
    if (!quaderr[chan]) return -3; /* S826_ERR_NOTREADY: no snapshot waiting */
    quaderr[chan] = 0;
    *value = (unsigned)counts[chan]; *tstamp = 0; *reason = 1u << 8;
    return 0;
}
int S826_WatchdogConfigWrite(unsigned board, unsigned config, unsigned timers[5]) {
    record("S826_WatchdogConfigWrite %u %u %u %u %u %u %u", board, config, timers[0], timers[1], timers[2],
           timers[3], timers[4]);
    CHECK("S826_WatchdogConfigWrite", board);
    if (!wren) return -2;
    wd_config = config; wd_timer0 = timers[0];
    return 0;
}
int S826_WatchdogEnableWrite(unsigned board, unsigned enable) {
    record("S826_WatchdogEnableWrite %u %u", board, enable);
    CHECK("S826_WatchdogEnableWrite", board);
    if (!wren) return -2;
    wd_enabled = enable ? 1 : 0;
    return 0;
}
int S826_WatchdogKick(unsigned board, unsigned data) {
    record("S826_WatchdogKick %u %u", board, data);
    CHECK("S826_WatchdogKick", board);
    if (data != 0x5A55AA5Au) return -2;
    kicks++;
    return 0;
}
