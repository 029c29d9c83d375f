/*
 * The C side of `stair bench bus`: the same ping-pong loop as the Rust one,
 * written directly against liblcm, so the two can be compared on one machine.
 * Compiled at run time by `stair bench bus` (cc + pkg-config lcm) and run
 * only inside its private network namespace.
 *
 *   lcm_pingpong echo   URL PING PONG
 *       Subscribes to PING and republishes every message, unchanged, on PONG.
 *       Prints "ready" once subscribed. Runs until killed (or its parent dies).
 *
 *   lcm_pingpong client URL PING PONG BYTES WARMUP TRIPS TIMEOUT_MS
 *       Publishes BYTES-byte messages on PING (the first 8 bytes carry a
 *       sequence number) and waits for the same sequence number on PONG.
 *       First a sync phase (short waits, until one answer arrives), then
 *       WARMUP unrecorded trips, then TRIPS recorded ones; a trip without an
 *       answer within TIMEOUT_MS is lost. Prints
 *           result TRIPS LOST WARMUP_LOST
 *       and then one line per recorded trip: nanoseconds, or -1 if lost.
 *
 * The protocol (sync phase, sequence numbers, timeouts, output) must stay the
 * same as the Rust client in ../bench.rs.
 */
#define _GNU_SOURCE
#include <lcm/lcm.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <time.h>
#include <unistd.h>

static const char *pong_channel;

static int64_t now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
}

static void on_ping(const lcm_recv_buf_t *rbuf, const char *channel, void *user)
{
    (void)channel;
    lcm_publish((lcm_t *)user, pong_channel, rbuf->data, rbuf->data_size);
}

static int run_echo(lcm_t *lcm, const char *ping)
{
    lcm_subscription_t *sub = lcm_subscribe(lcm, ping, on_ping, lcm);
    if (!sub) {
        fprintf(stderr, "lcm_pingpong: lcm_subscribe failed\n");
        return 1;
    }
    printf("ready\n");
    fflush(stdout);
    for (;;) {
        if (lcm_handle_timeout(lcm, 1000) < 0) {
            fprintf(stderr, "lcm_pingpong: lcm_handle_timeout failed\n");
            return 1;
        }
    }
}

struct wait_state {
    uint64_t want;
    int got;
};

static void on_pong(const lcm_recv_buf_t *rbuf, const char *channel, void *user)
{
    (void)channel;
    struct wait_state *st = user;
    uint64_t seq;
    if (rbuf->data_size < sizeof seq)
        return;
    memcpy(&seq, rbuf->data, sizeof seq);
    if (seq == st->want)
        st->got = 1;
}

/* One round trip: nanoseconds, -1 if no answer within timeout_ns, -2 on error. */
static int64_t trip(lcm_t *lcm, const char *ping, struct wait_state *st, uint8_t *payload,
                    unsigned size, uint64_t seq, int64_t timeout_ns)
{
    memcpy(payload, &seq, sizeof seq);
    st->want = seq;
    st->got = 0;
    int64_t t0 = now_ns();
    int64_t deadline = t0 + timeout_ns;
    if (lcm_publish(lcm, ping, payload, size) != 0)
        return -2;
    while (!st->got) {
        int64_t left = deadline - now_ns();
        if (left <= 0)
            return -1;
        if (lcm_handle_timeout(lcm, (int)((left + 999999) / 1000000)) < 0)
            return -2;
    }
    return now_ns() - t0;
}

static int run_client(lcm_t *lcm, const char *ping, const char *pong, unsigned size,
                      long warmup, long trips, long timeout_ms)
{
    struct wait_state st = {0, 0};
    if (!lcm_subscribe(lcm, pong, on_pong, &st)) {
        fprintf(stderr, "lcm_pingpong: lcm_subscribe failed\n");
        return 1;
    }
    if (size < 8)
        size = 8;
    uint8_t *payload = calloc(size, 1);
    int64_t *samples = calloc((size_t)trips + 1, sizeof *samples);
    if (!payload || !samples)
        return 1;
    for (unsigned k = 8; k < size; k++)
        payload[k] = (uint8_t)(k * 31u);
    int64_t timeout_ns = (int64_t)timeout_ms * 1000000;
    uint64_t seq = 0;

    /* Sync: until the echo answers once (at most ~5 s). */
    int synced = 0;
    for (int k = 0; k < 100 && !synced; k++) {
        int64_t r = trip(lcm, ping, &st, payload, size, ++seq, 50 * 1000000LL);
        if (r == -2)
            return 1;
        synced = r >= 0;
    }
    if (!synced) {
        fprintf(stderr, "lcm_pingpong: no answer from the echo process\n");
        return 2;
    }
    long warmup_lost = 0, lost = 0;
    for (long k = 0; k < warmup; k++) {
        int64_t r = trip(lcm, ping, &st, payload, size, ++seq, timeout_ns);
        if (r == -2)
            return 1;
        warmup_lost += r < 0;
    }
    for (long k = 0; k < trips; k++) {
        int64_t r = trip(lcm, ping, &st, payload, size, ++seq, timeout_ns);
        if (r == -2)
            return 1;
        lost += r < 0;
        samples[k] = r;
    }
    printf("result %ld %ld %ld\n", trips, lost, warmup_lost);
    for (long k = 0; k < trips; k++)
        printf("%lld\n", (long long)samples[k]);
    fflush(stdout);
    free(samples);
    free(payload);
    return 0;
}

int main(int argc, char **argv)
{
    /* Never outlive the benchmark that started us. */
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (getppid() == 1)
        return 1;
    int echo = argc == 5 && strcmp(argv[1], "echo") == 0;
    int client = argc == 9 && strcmp(argv[1], "client") == 0;
    if (!echo && !client) {
        fprintf(stderr,
                "usage: %s echo URL PING PONG\n"
                "       %s client URL PING PONG BYTES WARMUP TRIPS TIMEOUT_MS\n",
                argv[0], argv[0]);
        return 2;
    }
    lcm_t *lcm = lcm_create(argv[2]);
    if (!lcm) {
        fprintf(stderr, "lcm_pingpong: lcm_create(%s) failed\n", argv[2]);
        return 1;
    }
    pong_channel = argv[4];
    int rc = echo ? run_echo(lcm, argv[3])
                  : run_client(lcm, argv[3], argv[4], (unsigned)strtoul(argv[5], NULL, 10),
                               strtol(argv[6], NULL, 10), strtol(argv[7], NULL, 10),
                               strtol(argv[8], NULL, 10));
    lcm_destroy(lcm);
    return rc;
}
