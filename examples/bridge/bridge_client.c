/* A minimal C client of the origami-haptics bridge (docs/bridge.md): plain POSIX sockets, no libraries. The same
 * file compiles as C++ (g++ -x c++), the start of a C++ client.
 *
 * It speaks the bridge's transport, WebSocket text frames holding JSON (RFC 6455), as a client must: it sends the
 * opening handshake, masks every frame it sends and answers the server's pings. It sends a hello, a scene (a ground
 * plane and a kinematic box), a finger above the box, then moves the box up into the finger at 90 Hz for 1.5 s
 * with its velocity, printing the wrench of every 10th state message and the states per second it got. Given a
 * third argument N, it then times N round trips (a ping every 3 ms, answered once the haptic loop has applied it)
 * while it goes on streaming the box's pose at 90 Hz, and prints their median, 99th percentile and maximum: the
 * bridge's latency as a native application sees it (benchmarks/bridge.py runs it).
 *
 *   cc -std=c99 -Wall -Wextra -o bridge_client bridge_client.c
 *   ohd bridge &            # the simulated device on ws://127.0.0.1:8765
 *   ./bridge_client 127.0.0.1 8765 [N]
 *
 * For brevity it does not verify the server's Sec-WebSocket-Accept (it connects to loopback, or to a host that
 * checks the token it sends from $OHD_BRIDGE_TOKEN), does not reassemble fragmented frames (the bridge sends each
 * message in one frame), and finds values in the JSON by key instead of parsing it: a real client should use a
 * JSON library. Exit status: 0 if a normal force was rendered, 1 otherwise.
 */
#define _POSIX_C_SOURCE 200809L
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

static int send_all(int fd, const unsigned char *p, size_t n) {
    while (n > 0) {
        ssize_t k = send(fd, p, n, 0);
        if (k <= 0) return -1;
        p += k;
        n -= (size_t)k;
    }
    return 0;
}

static int recv_all(int fd, unsigned char *p, size_t n) {
    while (n > 0) {
        ssize_t k = recv(fd, p, n, 0);
        if (k <= 0) return -1;
        p += k;
        n -= (size_t)k;
    }
    return 0;
}

/* One client frame: FIN + opcode, the MASK bit and length, a masking key, the masked payload (RFC 6455 §5.2). */
static int ws_send(int fd, int opcode, const char *data, size_t n) {
    unsigned char head[14];
    size_t h = 0;
    head[h++] = (unsigned char)(0x80 | opcode);
    if (n < 126) {
        head[h++] = (unsigned char)(0x80 | n);
    } else if (n < 65536) {
        head[h++] = 0x80 | 126;
        head[h++] = (unsigned char)(n >> 8);
        head[h++] = (unsigned char)n;
    } else {
        head[h++] = 0x80 | 127;
        for (int i = 7; i >= 0; i--) head[h++] = (unsigned char)((uint64_t)n >> (8 * i));
    }
    unsigned char mask[4];
    for (int i = 0; i < 4; i++) mask[i] = (unsigned char)(rand() & 0xff);
    memcpy(head + h, mask, 4);
    h += 4;
    unsigned char *buf = (unsigned char *)malloc(h + n);
    if (!buf) return -1;
    memcpy(buf, head, h);
    for (size_t i = 0; i < n; i++) buf[h + i] = (unsigned char)data[i] ^ mask[i % 4];
    int r = send_all(fd, buf, h + n);
    free(buf);
    return r;
}

static int ws_text(int fd, const char *text) { return ws_send(fd, 1, text, strlen(text)); }

/* Read one frame; returns its opcode and a malloc'd, NUL-terminated payload in *out (server frames are unmasked). */
static int ws_recv(int fd, char **out, size_t *len) {
    unsigned char h[2];
    if (recv_all(fd, h, 2)) return -1;
    uint64_t n = h[1] & 0x7f;
    if (n == 126) {
        unsigned char e[2];
        if (recv_all(fd, e, 2)) return -1;
        n = ((uint64_t)e[0] << 8) | e[1];
    } else if (n == 127) {
        unsigned char e[8];
        if (recv_all(fd, e, 8)) return -1;
        n = 0;
        for (int i = 0; i < 8; i++) n = (n << 8) | e[i];
    }
    if (n > (1u << 24)) return -1; /* refuse absurd sizes */
    *out = (char *)malloc((size_t)n + 1);
    if (!*out) return -1;
    if (n && recv_all(fd, (unsigned char *)*out, (size_t)n)) return -1;
    (*out)[n] = 0;
    *len = (size_t)n;
    return h[0] & 0x0f;
}

static int ws_connect(const char *host, const char *port) {
    struct addrinfo hints, *res;
    memset(&hints, 0, sizeof hints);
    hints.ai_socktype = SOCK_STREAM;
    if (getaddrinfo(host, port, &hints, &res)) return -1;
    int fd = socket(res->ai_family, res->ai_socktype, res->ai_protocol);
    if (fd < 0 || connect(fd, res->ai_addr, res->ai_addrlen)) {
        freeaddrinfo(res);
        return -1;
    }
    freeaddrinfo(res);
    /* no Nagle: a small frame (a ping behind a pose) would otherwise wait for the ACK of the one before it */
    int one = 1;
    setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    /* the key is any 16 bytes in base64; a fixed one is allowed for a client that does not check the accept */
    char req[512];
    snprintf(req, sizeof req,
             "GET / HTTP/1.1\r\nHost: %s:%s\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
             "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n",
             host, port);
    if (send_all(fd, (const unsigned char *)req, strlen(req))) return -1;
    char resp[2048];
    size_t got = 0;
    while (got < sizeof resp - 1) { /* byte by byte up to the blank line: nothing of the first frame is eaten */
        if (recv(fd, resp + got, 1, 0) != 1) return -1;
        got++;
        if (got >= 4 && memcmp(resp + got - 4, "\r\n\r\n", 4) == 0) break;
    }
    resp[got] = 0;
    if (strncmp(resp, "HTTP/1.1 101", 12) != 0) {
        fprintf(stderr, "bridge refused the WebSocket upgrade: %.60s\n", resp);
        return -1;
    }
    return fd;
}

/* The numbers of the JSON array after "key": up to n of them; returns how many were read (null counts as 0). */
static int json_numbers(const char *json, const char *key, double *v, int n) {
    char pat[64];
    snprintf(pat, sizeof pat, "\"%s\":[", key);
    const char *p = strstr(json, pat);
    if (!p) return 0;
    p += strlen(pat);
    int k = 0;
    while (k < n && *p && *p != ']') {
        char *end;
        v[k] = strtod(p, &end);
        if (end == p) { /* null */
            v[k] = 0.0;
            end = (char *)p + 4;
        }
        k++;
        p = end;
        if (*p == ',') p++;
    }
    return k;
}

static double now_s(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static int by_value(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Time n round trips: a ping every 3 ms, each waited for (states that come meanwhile are read and dropped), the box
 * going up and down 0.5 mm at 1 mm/s (a triangle wave), its pose sent at 90 Hz. Prints the median, p99 and maximum; returns how many came back. */
static int time_round_trips(int fd, int n) {
    double *rtt = (double *)malloc(sizeof(double) * (size_t)(n > 0 ? n : 1));
    if (!rtt) return 0;
    char msg[256];
    double t0 = now_s(), next_pose = t0;
    int got = 0;
    for (int i = 0; i < n; i++) {
        double t = now_s() - t0;
        if (now_s() >= next_pose) {
            double phase = t - 1.0 * (int)(t / 1.0);                 /* 0..1 s */
            double v = phase < 0.5 ? 0.001 : -0.001;                  /* up for 0.5 s, then down */
            double z = 0.0205 + (phase < 0.5 ? 0.001 * phase : 0.001 * (1.0 - phase)) - 0.00025;
            snprintf(msg, sizeof msg, "{\"type\":\"pose\",\"t\":%.6f,\"objects\":[{\"id\":\"box\","
                     "\"pose\":[0,0,%.6f,1,0,0,0],\"velocity\":[0,0,%.6f,0,0,0]}]}", t, z, v);
            ws_text(fd, msg);
            next_pose += 1.0 / 90.0;
        }
        snprintf(msg, sizeof msg, "{\"type\":\"ping\",\"id\":%d}", i + 1);
        char want[32];
        snprintf(want, sizeof want, "\"id\":%d,", i + 1);
        double sent = now_s();
        ws_text(fd, msg);
        for (;;) { /* until this ping's pong, or 1 s */
            struct pollfd pfd = {fd, POLLIN, 0};
            int wait_ms = (int)((sent + 1.0 - now_s()) * 1e3);
            if (wait_ms <= 0 || poll(&pfd, 1, wait_ms) <= 0) break;
            char *data = NULL;
            size_t len = 0;
            int op = ws_recv(fd, &data, &len);
            if (op < 0 || op == 8) {
                free(data);
                free(rtt);
                return got;
            }
            if (op == 9) ws_send(fd, 10, data, len);
            int pong = op == 1 && strstr(data, "\"type\":\"pong\"") && strstr(data, want);
            free(data);
            if (pong) {
                rtt[got++] = now_s() - sent;
                break;
            }
        }
        struct timespec gap = {0, 3000000}; /* 3 ms between pings */
        nanosleep(&gap, NULL);
    }
    if (got > 0) {
        qsort(rtt, (size_t)got, sizeof(double), by_value);
        printf("round trip: n %d p50 %.3f ms p99 %.3f ms max %.3f ms\n", got, 1e3 * rtt[got / 2],
               1e3 * rtt[(int)(0.99 * (got - 1))], 1e3 * rtt[got - 1]);
    }
    free(rtt);
    return got;
}

int main(int argc, char **argv) {
    const char *host = argc > 1 ? argv[1] : "127.0.0.1";
    const char *port = argc > 2 ? argv[2] : "8765";
    const char *token = getenv("OHD_BRIDGE_TOKEN");
    int fd = ws_connect(host, port);
    if (fd < 0) {
        fprintf(stderr, "cannot connect to the bridge at %s:%s\n", host, port);
        return 1;
    }
    char msg[1024];
    snprintf(msg, sizeof msg, "{\"type\":\"hello\",\"version\":1,\"client\":\"c-example\",\"rate\":90,"
             "\"heartbeat\":0.25%s%s%s}", token ? ",\"token\":\"" : "", token ? token : "", token ? "\"" : "");
    ws_text(fd, msg);
    /* a ground plane and a 40 mm box whose top starts at z = 0.03 m, moved by this application */
    ws_text(fd, "{\"type\":\"scene\",\"objects\":["
                "{\"id\":\"ground\",\"type\":\"plane\"},"
                "{\"id\":\"box\",\"type\":\"box\",\"motion\":\"kinematic\",\"centre\":[0,0,0.01],"
                "\"half_extents\":[0.02,0.02,0.02],\"stiffness\":500}]}");
    /* the fingertip centre (radius 8 mm) 4 cm up, level: the box rises 5 mm into it */
    ws_text(fd, "{\"type\":\"fingers\",\"fingers\":[[0,0,0.043,1,0,0,0]]}");
    double t0 = now_s(), next = t0, fz_max = 0.0;
    int states = 0;
    while (now_s() - t0 < 1.5) {
        double t = now_s() - t0;
        if (now_s() >= next) {
            double v = 0.01, z = 0.01 + (t < 1.0 ? v * t : v); /* 10 mm/s for 1 s, then held */
            snprintf(msg, sizeof msg, "{\"type\":\"pose\",\"t\":%.6f,\"objects\":[{\"id\":\"box\","
                     "\"pose\":[0,0,%.6f,1,0,0,0],\"velocity\":[0,0,%.6f,0,0,0]}]}", t, z, t < 1.0 ? v : 0.0);
            ws_text(fd, msg);
            next += 1.0 / 90.0;
        }
        struct pollfd pfd = {fd, POLLIN, 0};
        int wait_ms = (int)((next - now_s()) * 1e3);
        if (poll(&pfd, 1, wait_ms > 0 ? wait_ms : 0) <= 0) continue;
        char *data = NULL;
        size_t n = 0;
        int op = ws_recv(fd, &data, &n);
        if (op < 0) {
            fprintf(stderr, "connection lost\n");
            return 1;
        }
        if (op == 9) ws_send(fd, 10, data, n); /* ping → pong */
        if (op == 8) {
            fprintf(stderr, "the bridge closed the connection\n");
            free(data);
            return 1;
        }
        if (op == 1 && strstr(data, "\"type\":\"error\"")) fprintf(stderr, "error reply: %s\n", data);
        if (op == 1 && strstr(data, "\"type\":\"state\"")) {
            double w[4] = {0, 0, 0, 0};
            if (json_numbers(data, "wrench", w, 4) == 4) {
                if (w[2] > fz_max) fz_max = w[2];
                if (states++ % 10 == 0)
                    printf("wrench Fx %.4f N  Fy %.4f N  Fz %.4f N  Mz %.5f N m\n", w[0], w[1], w[2], w[3]);
            }
        }
        free(data);
    }
    printf("max Fz %.4f N over %d state messages\n", fz_max, states);
    /* the stream is paced, not queued: on a loaded machine fewer states come than asked (docs/bridge.md) */
    printf("states: %d in %.2f s: %.1f/s (asked for 90)\n", states, now_s() - t0, states / (now_s() - t0));
    int pings = argc > 3 ? atoi(argv[3]) : 0;
    if (pings > 0 && time_round_trips(fd, pings) < pings) fprintf(stderr, "some pings had no pong within 1 s\n");
    ws_text(fd, "{\"type\":\"bye\"}");
    ws_send(fd, 8, "\x03\xe8", 2); /* close, 1000 normal */
    close(fd);
    return fz_max > 0.0 ? 0 : 1;
}
