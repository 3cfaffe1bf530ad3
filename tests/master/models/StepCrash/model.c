/* Test model: from t_fail on, the derivative evaluation inside doStep crashes the
 * process (mode 1: NULL dereference, 2: abort(), 3: exit(3), 5: exit(0), 6: _exit(0),
 * 7: stack overflow by unbounded recursion) or never returns (mode 4: sleeps forever),
 * so that the master's handling of a dying or hanging FMU can be tested; mode 8 makes
 * every evaluation from t_fail on sleep 1 ms (a long run that takes wall-clock time, not
 * CPU: the tests of time limits and of streaming).  Before it
 * sleeps, mode 4 creates the file named by the environment variable
 * STEPCRASH_HANG_FILE (when set): tests wait for that event instead of for a time. */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include <unistd.h>
#include "model_api.h"

int model_check(const Variables *v, char *msg, size_t len) { (void)v; (void)msg; (void)len; return 0; }
void model_initialize(Variables *v) { v->x = 0.0; }

/* Recursion the compiler cannot turn into a loop (each frame keeps a page alive) and
 * cannot prove endless (keep_going is volatile): it ends in a stack overflow. */
static volatile int keep_going = 1;
static int overflow(volatile char *previous) {
    volatile char page[4096];
    page[0] = (char)(previous ? previous[0] + 1 : 0);
    return keep_going ? overflow(page) + page[4095] : 0;
}

static void crash(int mode) {
    volatile int *volatile null_pointer = NULL;
    struct timespec second = {1, 0};
    switch (mode) {
    case 1: *null_pointer = 1; break;
    case 2: abort();
    case 3: exit(3);
    case 4: {
        const char *marker = getenv("STEPCRASH_HANG_FILE");
        FILE *f = marker ? fopen(marker, "w") : NULL;
        if (f) fclose(f);
        for (;;) nanosleep(&second, NULL);
    }
    case 5: exit(0);
    case 6: _exit(0);
    case 7: overflow(NULL); break;
    case 8: {
        struct timespec millisecond = {0, 1000000};
        nanosleep(&millisecond, NULL);
        break;
    }
    default: break;
    }
}

void model_calculate(Variables *v) {
    if (v->time >= v->t_fail) crash((int)v->mode);
    v->der_x = v->u;
}
void model_event_update(Variables *v, ModelEventInfo *info) { (void)v; (void)info; }
