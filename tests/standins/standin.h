/* Shared parts of the stand-in vendor libraries used by the driver tests: a call log and error injection.
 * Each stand-in records every call as one line "Function arg1 arg2 ..." and can be told to make a named function
 * return a given code on a given later call. Not a vendor library: it only has the same function signatures. */
#ifndef OHD_STANDIN_H
#define OHD_STANDIN_H
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#define LOG_CAP (1 << 22)
static char log_buf[LOG_CAP];
static size_t log_len = 0;
static char fail_name[64] = "";
static int fail_code = 0;
static int fail_countdown = -1; /* calls of fail_name still to pass before it fails; -1: no failure armed */
static int fail_sticky = 0;     /* keep failing once triggered */

static void record(const char *fmt, ...) {
    va_list ap;
    if (log_len >= LOG_CAP - 256) return; /* full: tests read and clear the log long before */
    va_start(ap, fmt);
    int n = vsnprintf(log_buf + log_len, LOG_CAP - log_len, fmt, ap);
    va_end(ap);
    if (n > 0) log_len += (size_t)n;
    log_buf[log_len++] = '\n';
    log_buf[log_len] = 0;
}

/* 0, or the injected code if this call of `name` is the one armed to fail */
static int injected(const char *name) {
    if (fail_countdown < 0 || strcmp(name, fail_name) != 0) return 0;
    if (fail_countdown > 0) { fail_countdown--; return 0; }
    if (!fail_sticky) fail_countdown = -1;
    return fail_code;
}

#define STANDIN_CONTROL(prefix)                                                                           \
    int prefix##_log(char *buf, int cap) {                                                                \
        int n = (int)log_len < cap - 1 ? (int)log_len : cap - 1;                                          \
        memcpy(buf, log_buf, (size_t)n);                                                                  \
        buf[n] = 0;                                                                                       \
        return (int)log_len;                                                                              \
    }                                                                                                     \
    void prefix##_clear_log(void) { log_len = 0; log_buf[0] = 0; }                                        \
    void prefix##_fail(const char *name, int code, int after, int sticky) {                               \
        strncpy(fail_name, name, sizeof fail_name - 1);                                                   \
        fail_code = code; fail_countdown = after; fail_sticky = sticky;                                   \
    }
#endif
