/* Integrator  dy/dt = u  whose native code misbehaves on purpose (legcosim containment test
 * FMU): the step that starts at t >= t_fail - h/2 segfaults (mode 1), calls exit(0) (mode 2),
 * never returns (mode 3), calls abort() (mode 4) or _exit(0) (mode 5, which no exit handler
 * sees); mode 6 starts a background child that keeps every inherited descriptor open (a pipe
 * to its host among them) for 30 s and then calls exit(3); mode 7 does the same but first
 * writes the start of a frame (a 4-byte length of 1000 and 3 bytes) to every pipe it can
 * write, then calls _exit(0). Mode 0 never misbehaves. With chatty = 1 every doStep also
 * prints a line to stdout (and flushes it), as careless models do.
 *
 * Until then the step is exact: with u held over [t, t+h], y(t+h) = y(t) + u h.
 */
#include <stdio.h>
#include <stdlib.h>
#include <sys/stat.h>
#include <unistd.h>

#include "integrator.h"

static void background_child(void) {
    if (fork() == 0) { /* keeps the parent's descriptors open, then goes */
        sleep(30);
        _exit(0);
    }
}

static void partial_frame(void) {
    static const unsigned char start[7] = {0, 0, 3, 232, 'K', 0, 0}; /* length 1000, big-endian */
    for (int fd = 3; fd < 256; fd++) {
        struct stat st;
        if (fstat(fd, &st) == 0 && S_ISFIFO(st.st_mode)) {
            ssize_t n = write(fd, start, sizeof start);
            (void)n;
        }
    }
}

Status model_do_step(ModelInstance *m, double h) {
    if (V(chatty) != 0.0) {
        printf("faulty_native: doStep at t = %.17g\n", m->time);
        fflush(stdout);
    }
    if (failing_step(m, h)) {
        int mode = (int)V(mode);
        if (mode == 1) {
            volatile int *p = NULL;
            *p = 42; /* SIGSEGV */
        } else if (mode == 2) {
            exit(0);
        } else if (mode == 3) {
            for (volatile unsigned long k = 0;; k++) {
            }
        } else if (mode == 4) {
            abort();
        } else if (mode == 5) {
            _exit(0);
        } else if (mode == 6) {
            fflush(stdout);
            background_child();
            exit(3);
        } else if (mode == 7) {
            fflush(stdout);
            background_child();
            partial_frame();
            _exit(0);
        }
    }
    return integrate(m, h);
}
