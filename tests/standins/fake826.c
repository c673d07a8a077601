/* Stand-in for Sensoray's lib826_64.so with the signatures of 826api.h, for the driver tests: it records every
 * call, keeps the DAC setpoints (run and safe mode), plays back counter values the test sets, and emulates the
 * safe-mode write protection, the watchdog's safe mode and quadrature-error snapshots. */
#include "standin.h"

#include <fcntl.h>
#include <signal.h>
#include <stdlib.h>
#include <sys/mman.h>
#include <time.h>
#include <unistd.h>

#define NB 16
/* a run-mode DAC channel whose output no longer follows its writes (a stuck output stage): the write "succeeds",
 * the setpoint stays; -1: none. Only S826_DacRead can tell. */
static int dac_stuck = -1;
/* The board's state lives in shared memory, as a real board's registers live outside the process: anonymous
 * (shared with the watchdog timer process) or, with $OHD_FAKE826_STATE, a file that another process (the test) maps
 * too, so the outputs can be read after the program that drove them was killed. */
struct board {
    int boards_present, is_open;
    unsigned dac_run[8], dac_safe[8], range_run[8], range_safe[8];
    int counts[6];
    unsigned mode[6], running[6];
    int quaderr[6];
    unsigned wren, wd_enabled, wd_config, wd_timer0, saf, kicks;
    long long last_kick_ns, trip_ns, deadline_ns;
    int timer_pid, timer_on;
};
static struct board local_board = {.boards_present = 1};
static struct board *st = &local_board;
#define boards_present (st->boards_present)
#define is_open (st->is_open)
#define dac_run (st->dac_run)
#define dac_safe (st->dac_safe)
#define range_run (st->range_run)
#define range_safe (st->range_safe)
#define counts (st->counts)
#define mode (st->mode)
#define running (st->running)
#define quaderr (st->quaderr)
#define wren (st->wren)
#define wd_enabled (st->wd_enabled)
#define wd_config (st->wd_config)
#define wd_timer0 (st->wd_timer0)
#define saf (st->saf)
#define kicks (st->kicks)

static long long now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (long long)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

/* map the state: the file $OHD_FAKE826_STATE (or `path`) if given, else anonymous shared memory */
static void map_state(const char *path) {
    void *m;
    if (path && *path) {
        int fd = open(path, O_RDWR | O_CREAT, 0600);
        if (fd < 0) return;
        off_t size = lseek(fd, 0, SEEK_END);
        int fresh = size < (off_t)sizeof(struct board);
        if (fresh && ftruncate(fd, sizeof(struct board)) != 0) { close(fd); return; }
        m = mmap(NULL, sizeof(struct board), PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
        close(fd);
        if (m == MAP_FAILED) return;
        if (fresh) memcpy(m, &local_board, sizeof local_board);
    } else {
        m = mmap(NULL, sizeof(struct board), PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
        if (m == MAP_FAILED) return;
        memcpy(m, &local_board, sizeof(struct board));
    }
    st = (struct board *)m;
}
__attribute__((constructor)) static void init_state(void) {
    map_state(getenv("OHD_FAKE826_STATE"));
    const char *t = getenv("OHD_FAKE826_TIMER");
    if (t && *t == '1') st->timer_on = 1;
}

/* The watchdog's timer 0, as a process of its own (the board's counter keeps running whatever the program does):
 * it polls every 100 µs and, once the armed watchdog has not been kicked for timer0 × 20 ns, switches the board
 * to safe mode (every DAC to its safe-mode value). It ends when the watchdog is disarmed, or a while after the
 * program that armed it is gone and it has fired. Only async-signal-safe calls after fork(). */
static void start_timer(void) {
    if (!st->timer_on) return;
    if (st->timer_pid > 0 && kill(st->timer_pid, 0) == 0) return;
    pid_t parent = getpid();
    pid_t pid = fork();
    if (pid != 0) { if (pid > 0) st->timer_pid = pid; return; }
    struct timespec tick = {0, 100000};
    long long born = now_ns(), gone_since = 0;
    for (;;) {
        nanosleep(&tick, NULL);
        long long t = now_ns();
        if (!wd_enabled) _exit(0);
        long long timeout = (long long)wd_timer0 * 20LL;
        if (!saf && t - st->last_kick_ns > timeout) {
            st->deadline_ns = st->last_kick_ns + timeout;
            st->trip_ns = t;
            saf = 1;
        }
        if (getppid() != parent) { if (!gone_since) gone_since = t; }
        if (gone_since && saf && t - gone_since > 2000000000LL) _exit(0);
        if (t - born > 600000000000LL) _exit(0);
    }
}

STANDIN_CONTROL(fake826)
void fake826_reset(int boards) {
    boards_present = boards; is_open = 0; wren = wd_enabled = wd_config = wd_timer0 = saf = kicks = 0;
    memset(dac_run, 0, sizeof dac_run); memset(dac_safe, 0, sizeof dac_safe);
    memset(counts, 0, sizeof counts); memset(mode, 0, sizeof mode); memset(running, 0, sizeof running);
    memset(quaderr, 0, sizeof quaderr);
    st->last_kick_ns = st->trip_ns = st->deadline_ns = 0;
    fail_countdown = -1; log_len = 0; log_buf[0] = 0;
    dac_stuck = -1;
}
/* the test process: map the same state file as the program under test */
/* (never initialises the file: a file the program has created but not yet sized and filled is refused, -1, and the
 * test retries; mapping it as fresh would overwrite the program's state with this process's blank board) */
int fake826_attach(const char *path) {
    int fd = open(path, O_RDWR);
    if (fd < 0) return -1;
    off_t size = lseek(fd, 0, SEEK_END);
    if (size < (off_t)sizeof(struct board)) { close(fd); return -1; }
    void *m = mmap(NULL, sizeof(struct board), PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    close(fd);
    if (m == MAP_FAILED) return -1;
    st = (struct board *)m;
    return 0;
}
void fake826_timer(int on) { st->timer_on = on; }
/* (time the timer fired, time it should have: last kick + timeout, last kick) [ns, CLOCK_MONOTONIC] */
void fake826_trip_times(long long *fired, long long *due, long long *last_kick) {
    *fired = st->trip_ns; *due = st->deadline_ns; *last_kick = st->last_kick_ns;
}
unsigned fake826_safe_mode(void) { return saf; }
void fake826_set_counts(unsigned chan, int value) { if (chan < 6) counts[chan] = value; }
void fake826_quaderr(unsigned chan) { if (chan < 6) quaderr[chan] = 1; }
void fake826_trip(void) { if (wd_enabled) saf = 1; }
unsigned fake826_dac(unsigned chan, unsigned safemode) { return chan < 8 ? (safemode ? dac_safe[chan] : dac_run[chan]) : 0; }
unsigned fake826_output(unsigned chan) { return chan < 8 ? (saf ? dac_safe[chan] : dac_run[chan]) : 0; }
unsigned fake826_watchdog(unsigned *config, unsigned *timer0) { *config = wd_config; *timer0 = wd_timer0; return wd_enabled; }
unsigned fake826_kicks(void) { return kicks; }
void fake826_stick_dac(int chan) { dac_stuck = chan; }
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
    if (safemode) { if (!wren) return -2; dac_safe[chan] = setpoint; } else if ((int)chan != dac_stuck) dac_run[chan] = setpoint;
    return 0;
}
int S826_DacRead(unsigned board, unsigned chan, unsigned *range, unsigned *setpoint, unsigned safemode) {
    record("S826_DacRead %u %u %u", board, chan, safemode);
    CHECK("S826_DacRead", board);
    if (chan >= 8) return -2;
    *range = safemode ? range_safe[chan] : range_run[chan];
    *setpoint = safemode ? dac_safe[chan] : dac_run[chan];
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
    if (wd_enabled) { st->last_kick_ns = now_ns(); start_timer(); }
    return 0;
}
int S826_WatchdogKick(unsigned board, unsigned data) {
    record("S826_WatchdogKick %u %u", board, data);
    CHECK("S826_WatchdogKick", board);
    if (data != 0x5A55AA5Au) return -2;
    kicks++;
    st->last_kick_ns = now_ns();
    return 0;
}
