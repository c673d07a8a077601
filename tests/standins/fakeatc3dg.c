/* Stand-in for the trakSTAR ATC3DG library with the signatures of ATC3DG.h, for the driver tests: it records
 * every call, checks the record size and format the driver asks for, and plays back samples the test pushes. */
#include "standin.h"

typedef struct { double rate, plf, range; int agc, boards, sensors, transmitters, txrunning, metric; } SYSCFG;
typedef struct { double x, y, z, q[4], time; unsigned short quality; } REC; /* DOUBLE_POSITION_QUATERNION_TIME_Q */

#define QCAP 4096
static REC queue[QCAP];
static unsigned long qstatus[QCAP];
static int qlen = 0, qpos = -1;
static int initialised = 0, format = 12, metric = 0, sensors = 4;
static short tx = -1;

STANDIN_CONTROL(fakeatc)
void fakeatc_reset(int n_sensors) {
    qlen = 0; qpos = -1; initialised = 0; format = 12; metric = 0; tx = -1; sensors = n_sensors;
    fail_countdown = -1; log_len = 0; log_buf[0] = 0;
}
void fakeatc_push(double x, double y, double z, double qw, double qx, double qy, double qz, double t,
                  unsigned short quality, unsigned long status) {
    if (qlen >= QCAP) return;
    REC r = {x, y, z, {qw, qx, qy, qz}, t, quality};
    queue[qlen] = r; qstatus[qlen] = status; qlen++;
}
int fakeatc_state(int *fmt, int *met, int *transmitter) { *fmt = format; *met = metric; *transmitter = tx; return initialised; }

int InitializeBIRDSystem(void) {
    record("InitializeBIRDSystem");
    int e = injected("InitializeBIRDSystem");
    if (e) return e;
    initialised = 1;
    return 0;
}
int GetBIRDSystemConfiguration(SYSCFG *c) {
    record("GetBIRDSystemConfiguration");
    int e = injected("GetBIRDSystemConfiguration");
    if (e) return e;
    if (!initialised) return (int)(0x80000000u | 47u); /* BIRD_ERROR_SYSTEM_UNINITIALIZED */
    c->rate = 80.0; c->plf = 50.0; c->range = 36.0; c->agc = 0; c->boards = 1; c->sensors = sensors;
    c->transmitters = 1; c->txrunning = tx; c->metric = metric;
    return 0;
}
int SetSystemParameter(int type, void *buf, int size) {
    record("SetSystemParameter %d %d", type, size);
    int e = injected("SetSystemParameter");
    if (e) return e;
    if (!initialised) return (int)(0x80000000u | 47u);
    if (type == 0) { if (size != 2) return (int)(0x80000000u | 10u); tx = *(short *)buf; }
    else if (type == 5) { if (size != 4) return (int)(0x80000000u | 10u); metric = *(int *)buf; }
    else if (type == 3) { if (size != 8) return (int)(0x80000000u | 10u); }
    return 0;
}
int SetSensorParameter(unsigned short id, int type, void *buf, int size) {
    record("SetSensorParameter %u %d %d", id, type, size);
    int e = injected("SetSensorParameter");
    if (e) return e;
    if (id >= sensors) return (int)(0x80000000u | 16u); /* BIRD_ERROR_INVALID_DEVICE_ID */
    if (type == 0) { if (size != 4) return (int)(0x80000000u | 10u); format = *(int *)buf; }
    return 0;
}
int GetAsynchronousRecord(unsigned short id, void *rec, int size) {
    record("GetAsynchronousRecord %u %d", id, size);
    int e = injected("GetAsynchronousRecord");
    if (e) return e;
    if (format != 28 || size != (int)sizeof(REC)) return (int)(0x80000000u | 28u); /* INCORRECT_RECORD_SIZE */
    if (qpos + 1 < qlen) qpos++;            /* the newest sample; the last one again when nothing new came */
    if (qpos < 0) return (int)(0x80000000u | 9u); /* COMMAND_TIME_OUT: nothing measured yet */
    memcpy(rec, &queue[qpos], sizeof(REC));
    if (metric == 0) { REC *r = rec; r->x /= 25.4; r->y /= 25.4; r->z /= 25.4; } /* inches unless metric */
    return 0;
}
unsigned long GetSensorStatus(unsigned short id) {
    record("GetSensorStatus %u", id);
    if (id >= sensors) return 0x20; /* NON_EXISTENT */
    return qpos >= 0 ? qstatus[qpos] : 0x40;
}
int GetErrorText(int code, char *buf, int size, int type) {
    record("GetErrorText %d %d", code, type);
    snprintf(buf, (size_t)size, "stand-in error %d", code & 0xFFFF);
    return 0;
}
int CloseBIRDSystem(void) { record("CloseBIRDSystem"); initialised = 0; return 0; }
