/* Integrator  dy/dt = u  that fails on purpose (legcosim fault-handling test FMU).
 *
 * With u held over [t, t+h] the step is exact: y(t+h) = y(t) + u h. The step that starts
 * at t >= t_fail - h/2 logs an error and returns Error (the glue then puts the instance in
 * its error state), so an importer with step h sees the failure at the communication point
 * t = t_fail when t_fail is a multiple of h.
 */
#include "integrator.h"

Status model_do_step(ModelInstance *m, double h) {
    if (failing_step(m, h)) {
        logError(m, "simulated fault: doStep at t = %.17g refused (t_fail = %g)", m->time,
                 V(t_fail));
        return Error;
    }
    return integrate(m, h);
}
