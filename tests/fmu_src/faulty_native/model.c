/* Integrator  dy/dt = u  whose native code misbehaves on purpose (legcosim containment test
 * FMU): the step that starts at t >= t_fail - h/2 segfaults (mode 1), calls exit(0) (mode 2),
 * never returns (mode 3) or calls abort() (mode 4); mode 0 never misbehaves. With chatty = 1
 * every doStep also prints a line to stdout (and flushes it), as careless models do.
 *
 * Until then the step is exact: with u held over [t, t+h], y(t+h) = y(t) + u h.
 */
#include <stdio.h>
#include <stdlib.h>

#include "integrator.h"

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
        }
    }
    return integrate(m, h);
}
