/* legcosim FMU glue: the interface between one model (model.c) and the FMI 2.0 / 3.0
 * co-simulation wrappers (fmi2Functions.c, fmi3Functions.c), both built on instance.c.
 *
 * The layout follows the Modelica Reference-FMUs (BSD 2-Clause, Modelica Association
 * Project "FMI"): a per-FMU generated config.h, one model instance struct allocated per
 * instantiation (no global state), variables addressed by value reference. This is an
 * independent, much smaller implementation: co-simulation (and, for a model with continuous
 * states, Model Exchange without events: exchange.c), Float64, Integer / Int32, Enumeration
 * and Boolean variables (all stored as doubles), fixed parameters only, no event mode in
 * co-simulation.
 *
 * What a model (model.c) provides:
 *
 *   struct ModelData { ... };                        -- per-instance model memory
 *   const size_t modelDataSize = sizeof(struct ModelData);
 *   Status model_initialize(ModelInstance *m);
 *       Called when leaving initialization mode (and when outputs are read in
 *       initialization mode). Check the parameters (logError + return Error on a bad value;
 *       check_parameters checks a table of positive ones),
 *       precompute the discretisation into m->data and set the initial outputs in m->v.
 *       Must not depend on having been called before (it may be called more than once).
 *   Status model_do_step(ModelInstance *m, double h);
 *       Advance the model from m->time to m->time + h with the inputs in m->v held
 *       constant (zero-order hold), then write the outputs at m->time + h into m->v.
 *       The glue updates m->time afterwards.
 *
 * Outputs are only written by model_initialize and model_do_step: the FMUs have no direct
 * feedthrough in step mode (ModelStructure declares dependencies="" for every output),
 * except a model whose table says "feedthrough": true (config.h: MODEL_FEEDTHROUGH 1): it
 * also provides
 *   Status model_outputs(ModelInstance *m);
 *       Called before every get in step mode: write the outputs for the inputs in m->v
 *       (direct feedthrough) without advancing the model.
 * The
 * *initial* outputs may read inputs set in initialization mode (declared per output with
 * initialDependencies in variables.json); setting an input before the end of initialization
 * marks the instance dirty, so model_initialize runs again with the new values.
 *
 * All values live in m->v[], indexed by value reference; vr 0 is the independent variable
 * "time". config.h (generated from the FMU's variables.json by runner/fmubuild.py) defines
 * VR_<name> for every variable, so model code reads parameters and inputs as V(tau), V(u)
 * and writes outputs as V(y) = ...
 */
#ifndef LEGCOSIM_MODEL_H
#define LEGCOSIM_MODEL_H

#include <stddef.h>
#include <stdbool.h>

typedef enum { OK = 0, Warning = 1, Discard = 2, Error = 3, Fatal = 4 } Status;

typedef enum {
    CausalityIndependent = 0,
    CausalityParameter,
    CausalityCalculatedParameter,
    CausalityInput,
    CausalityOutput,
    CausalityLocal
} Causality;

/* the FMI type of a variable; every value is stored as a double in m->v[] (an Integer or
 * Enumeration holds an integral value, a Boolean 0 or 1) */
typedef enum { TypeReal = 0, TypeInteger, TypeBoolean } VariableType;

typedef struct {
    const char *name;
    Causality causality;
    double start;
    double min;
    double max;
    VariableType type;
} VariableInfo;

#include "config.h"   /* MODEL_IDENTIFIER_STRING, INSTANTIATION_TOKEN, NUMBER_OF_VARIABLES, VR_* */

typedef enum {
    StateInstantiated       = 1 << 0,
    StateInitializationMode = 1 << 1,
    StateStepMode           = 1 << 2,
    StateTerminated         = 1 << 3,
    StateError              = 1 << 4,
    StateEventMode          = 1 << 5   /* Model Exchange; its continuous-time mode is step mode */
} ModelState;

typedef struct ModelInstance ModelInstance;

/* version-specific log sink installed by the FMI 2/3 wrapper */
typedef void (*LogSink)(ModelInstance *m, Status status, const char *category,
                        const char *message);

struct ModelInstance {
    double time;
    double v[NUMBER_OF_VARIABLES];  /* values by value reference, v[0] = time */
    void *data;                     /* modelDataSize bytes of model memory (zeroed) */
    ModelState state;
    bool dirty;                     /* a parameter/input changed since model_initialize */
    bool modelExchange;             /* instantiated for Model Exchange (MODEL_EXCHANGE only) */
    bool loggingOn;
    bool stopTimeDefined;
    double startTime;
    double stopTime;
    char *instanceName;
    LogSink logSink;
    void *cbLogger;                 /* the importer's callback and environment */
    void *cbEnvironment;
};

#define V(name) (m->v[VR_##name])

/* provided by model.c */
extern const size_t modelDataSize;
Status model_initialize(ModelInstance *m);
Status model_do_step(ModelInstance *m, double h);
#if MODEL_FEEDTHROUGH
Status model_outputs(ModelInstance *m);
#endif

#ifdef MODEL_EXCHANGE
/* Model Exchange, for a model with NUMBER_OF_STATES continuous states (config.h defines
 * MODEL_EXCHANGE when fmu.yaml names them; exchange.c and fmi<2|3>ModelExchange.c are built
 * in then). The model provides, besides model_initialize (which sets the initial states)
 * and model_do_step (co-simulation):
 *   model_get_states(m, x)   -- the states, in the order fmu.yaml names them
 *   model_set_states(m, x)   -- take these states (and write the outputs that are states)
 *   model_derivatives(m, dx) -- their derivatives at m->time, the states and the inputs */
void model_get_states(ModelInstance *m, double x[]);
void model_set_states(ModelInstance *m, const double x[]);
Status model_derivatives(ModelInstance *m, double dx[]);

/* provided by exchange.c */
Status instance_set_time(ModelInstance *m, double t);
Status instance_set_states(ModelInstance *m, const char *function, const double x[],
                           size_t nx);
Status instance_get_states(ModelInstance *m, const char *function, double x[], size_t nx);
Status instance_get_derivatives(ModelInstance *m, const char *function, double dx[],
                                size_t nx);
Status instance_update_derivatives(ModelInstance *m);
Status instance_get_nominals(ModelInstance *m, const char *function, double x[], size_t nx);
Status instance_get_indicators(ModelInstance *m, const char *function, size_t nz);
Status instance_enter_event_mode(ModelInstance *m);
Status instance_enter_continuous_time_mode(ModelInstance *m);
void instance_no_discrete_states(bool *need, bool *terminate, bool *nominals, bool *values,
                                 bool *next_defined, double *next_time);
#endif

/* provided by instance.c */
extern const VariableInfo modelVariables[NUMBER_OF_VARIABLES];

/* A parameter that model_initialize requires to be > 0 (strict) or >= 0. */
typedef struct {
    unsigned vr;
    const char *name;
    int strict;
} ParameterCheck;

/* Check the n parameters of `checks`: on the first bad value log "<model>: parameter '<name>'
 * = <value> must be > 0" (or ">= 0") and return Error; else OK. */
Status check_parameters(ModelInstance *m, const char *model, const ParameterCheck checks[],
                        size_t n);

void logError(ModelInstance *m, const char *format, ...)
#ifdef __GNUC__
    __attribute__((format(printf, 2, 3)))
#endif
    ;
void logEvent(ModelInstance *m, const char *format, ...)
#ifdef __GNUC__
    __attribute__((format(printf, 2, 3)))
#endif
    ;

ModelInstance *instance_new(const char *instanceName, LogSink sink, void *cbLogger,
                            void *cbEnvironment, bool loggingOn);
void instance_free(ModelInstance *m);
Status instance_reset(ModelInstance *m);
Status instance_check_state(ModelInstance *m, const char *function, int allowed);
Status instance_setup(ModelInstance *m, double startTime, bool stopTimeDefined,
                      double stopTime);
Status instance_enter_initialization(ModelInstance *m);
Status instance_exit_initialization(ModelInstance *m);
Status instance_terminate(ModelInstance *m);
Status instance_get_float64(ModelInstance *m, const char *function, const unsigned int vr[],
                            size_t nvr, double value[]);
Status instance_set_float64(ModelInstance *m, const char *function, const unsigned int vr[],
                            size_t nvr, const double value[]);
/* the same for variables of `type` (values as doubles; the caller converts) */
Status instance_get_values(ModelInstance *m, const char *function, VariableType type,
                           const unsigned int vr[], size_t nvr, double value[]);
Status instance_set_values(ModelInstance *m, const char *function, VariableType type,
                           const unsigned int vr[], size_t nvr, const double value[]);
Status instance_no_variables(ModelInstance *m, const char *function, const char *type,
                             size_t nvr);
Status instance_do_step(ModelInstance *m, double t, double h);
Status instance_unsupported(ModelInstance *m, const char *function);

/* FMU state snapshots (get/set/free/serialize) */
size_t instance_state_size(void);
Status instance_get_state(ModelInstance *m, void **state);
Status instance_set_state(ModelInstance *m, const void *state);
void instance_free_state(void *state);
Status instance_serialize_state(ModelInstance *m, const void *state, unsigned char *buffer,
                                size_t size);
Status instance_deserialize_state(ModelInstance *m, const unsigned char *buffer, size_t size,
                                  void **state);

#endif /* LEGCOSIM_MODEL_H */
