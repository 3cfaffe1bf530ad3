/* Test model of process isolation: dx/dt = u until t_bad; from t_bad on, in doStep,
 * the model misbehaves:
 *   how = 1: writes garbage to the descriptors 0..20 and to stdout (printf), every
 *            step, then goes on normally;
 *   how = 2: stops its own process (SIGSTOP);
 *   how = 3: forks; both processes hang (sleep forever) holding every descriptor;
 *   how = 4: forks; the copy hangs holding every descriptor, the FMU exits (code 3);
 *   how = 5: busy loop (spins on the CPU forever). */
#define _POSIX_C_SOURCE 200809L
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>
#include "model_api.h"

int model_check(const Variables *v, char *msg, size_t len) { (void)v; (void)msg; (void)len; return 0; }
void model_initialize(Variables *v) { v->x = 0.0; }

static void garbage(void)
{
    static const char junk[] = "\xff\xfe garbage \x00\x01\x1e\n";
    for (int fd = 0; fd <= 20; fd++) {
        ssize_t ignored = write(fd, junk, sizeof junk - 1);
        (void)ignored;
    }
    printf("garbage from printf\n");
}

void model_calculate(Variables *v)
{
    if (v->time >= v->t_bad) {
        if (v->how == 1) {
            garbage();
        } else if (v->how == 2) {
            raise(SIGSTOP);
        } else if (v->how == 3 || v->how == 4) {
            pid_t pid = fork();
            if (pid == 0 || v->how == 3)
                for (;;) sleep(1);
            exit(3);
        } else if (v->how == 5) {
            volatile unsigned long spins = 0;
            for (;;) spins++;
        }
    }
    v->der_x = v->u;
}

void model_event_update(Variables *v, ModelEventInfo *info) { (void)v; (void)info; }
