/*
 * The FMI-version-free core of every plant FMU: the instance, its modes, checked
 * get/set by value reference, the embedded solver step (Co-Simulation), the
 * Model Exchange primitives and FMU state snapshots.  fmi2_glue.c and fmi3_glue.c
 * translate the standard's calls onto these functions.
 */
#ifndef CORE_H
#define CORE_H

#include <stddef.h>
#include "model_info.h"

/* Status codes; same order as fmi2Status and fmi3Status. */
typedef enum { ST_OK = 0, ST_WARNING = 1, ST_DISCARD = 2, ST_ERROR = 3, ST_FATAL = 4 } Status;

/* Modes (bit flags, so that allowed sets can be tested with &). */
typedef enum {
    MODE_INSTANTIATED = 1 << 0,
    MODE_INIT = 1 << 1,
    MODE_STEP = 1 << 2,        /* Co-Simulation: step mode / stepComplete */
    MODE_EVENT = 1 << 3,       /* Model Exchange */
    MODE_CONT = 1 << 4,        /* Model Exchange: continuous-time mode */
    MODE_TERMINATED = 1 << 5,
    MODE_ERROR = 1 << 6
} Mode;

typedef enum { KIND_ME = 0, KIND_CS = 1 } Kind;

/* Everything that changes during a simulation, with the model's part that follows it
 * in the same block (CoreLayout): copied verbatim by Get/SetFMUstate. */
typedef struct {
    int mode;
    int dirty;                   /* calculated values out of date */
    double next_event_time;      /* INFINITY if none */
    double h;                    /* solver: suggested next step, 0 = not yet chosen */
    int z_valid;
    double start_time;
    int terminated;              /* the model asked to terminate (ModelEventInfo.terminate) */
    unsigned long n_steps, n_rejected, n_events;
    int rel_tol_set;             /* rel_tol was set by the importer: the experiment
                                  * tolerance does not replace it */
} CoreState;

/* Where the model's part of a state block lies: byte offsets from its start (the
 * CoreState) of
 *   vars    the Variables (MODEL_INFO.vars_size bytes);
 *   z_prev  the event indicators after the last accepted step (nz doubles);
 *   u_der, u_ref, u_tref  Co-Simulation input derivatives (FMI 2
 *           fmi2SetRealInputDerivatives), nu doubles each, per continuous Real input
 *           (MODEL_U_VR): over a step the input is u_ref + u_der (t - u_tref), where
 *           (u_tref, u_ref) is the last time the value or the derivative was set and the
 *           value then; u_der = 0 (none set) leaves the input as set (held);
 * and size, the bytes of the block.  The same for every instance of a model. */
typedef struct {
    size_t vars, z_prev, u_der, u_ref, u_tref, size;
} CoreLayout;

struct Instance;
typedef void (*CoreLogFn)(struct Instance *inst, Status status, const char *category,
                          const char *message);

typedef struct Instance {
    CoreState *s;                /* the state block (layout.size bytes) */
    /* into the block s: */
    Variables *v;
    double *z_prev, *u_der, *u_ref, *u_tref;
    CoreLayout layout;
    unsigned char *saved;        /* layout.size bytes: a copy to roll back a failed set */
    double *work;                /* the Co-Simulation step's arrays (core_do_step) */
    char *name;
    Kind kind;
    int logging_on;
    CoreLogFn log_fn;
    /* FMI 3 Co-Simulation event mode (instantiated with eventModeUsed, the model declaring
     * has_event_mode): doStep stops at an event and leaves it to the importer's Event
     * Mode; cs_early_return: it may stop before the end of the step (earlyReturnAllowed
     * and might_return_early), else only an event at the end of the step is left to the
     * importer and earlier ones are handled inside doStep as without event mode. */
    int cs_event_mode;
    int cs_early_return;
    int event_pending;           /* doStep stopped at an event at the current time, not yet
                                  * handled */
    int inputs_move;             /* in core_do_step: an input derivative is not 0 */
} Instance;

/* Snapshot stored by Get/SetFMUstate: the magic, then a state block (CoreLayout; s is
 * its start, allocated with the rest of the block after it). */
typedef struct {
    unsigned long magic;
    CoreState s;
} CoreSnapshot;

#define CORE_SNAPSHOT_MAGIC 0x434f534dUL

/* Life cycle. */
int core_init(Instance *inst, const char *name, Kind kind, int logging_on, CoreLogFn log_fn);
void core_free(Instance *inst);
void core_reset(Instance *inst);

/* The current time (the variable time). */
double core_time(const Instance *inst);

/* Logging: printf-like; errors are always logged, other messages only if logging is on. */
void core_log(Instance *inst, Status status, const char *category, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

/* "<prefix><given>: expected <MODEL_INFO.guid>." into msg (truncated to len): the message of a
 * wrong instantiation token, before an instance exists.  '%' in the given token becomes
 * '?' (FMI 2 loggers take the message as a printf format). */
void core_format_token(char *msg, size_t len, const char *prefix, const char *given);

/* Return non-zero (and log "Illegal call sequence") if inst->s->mode is not in allowed. */
int core_bad_mode(Instance *inst, const char *function, int allowed);
/* Return non-zero (and log) if a pointer argument is NULL while n > 0. */
int core_null_arg(Instance *inst, const char *function, const char *arg, const void *p, size_t n);

/* Value access; type is one of VT_REAL, VT_INTEGER, VT_BOOLEAN. */
Status core_get_real(Instance *inst, const char *fn, const unsigned int vr[], size_t n, double value[]);
Status core_get_int(Instance *inst, const char *fn, const unsigned int vr[], size_t n, int value[]);
Status core_get_bool(Instance *inst, const char *fn, const unsigned int vr[], size_t n, int value[]);
Status core_set_real(Instance *inst, const char *fn, const unsigned int vr[], size_t n, const double value[]);
Status core_set_int(Instance *inst, const char *fn, const unsigned int vr[], size_t n, const int value[]);
Status core_set_bool(Instance *inst, const char *fn, const unsigned int vr[], size_t n, const int value[]);

/* Typed access (FMI 3 numeric types and arrays): values holds nvalues elements of the
 * C type of `type`, the variables' elements in order (an array's count of them). */
Status core_get_typed(Instance *inst, const char *fn, const unsigned int vr[], size_t nvr,
                      VarType type, void *values, size_t nvalues);
Status core_set_typed(Instance *inst, const char *fn, const unsigned int vr[], size_t nvr,
                      VarType type, const void *values, size_t nvalues);
/* Strings (pointers into the instance, valid until the next call) and binaries. */
Status core_get_string(Instance *inst, const char *fn, const unsigned int vr[], size_t n,
                       const char *values[]);
Status core_set_string(Instance *inst, const char *fn, const unsigned int vr[], size_t n,
                       const char *const values[]);
Status core_get_binary(Instance *inst, const char *fn, const unsigned int vr[], size_t n,
                       size_t sizes[], const unsigned char *values[]);
Status core_set_binary(Instance *inst, const char *fn, const unsigned int vr[], size_t n,
                       const size_t sizes[], const unsigned char *const values[]);


/* Bounded work of one Co-Simulation doStep: at most CORE_STEP_BUDGET internal solver
 * steps (accepted + rejected) and as many events, plus CORE_STEPS_PER_MAX_STEP per
 * max_step the communication step covers; a communication step needing more than
 * CORE_MAX_STEPS_PER_DOSTEP steps of max_step is refused at once. */
#define CORE_STEP_BUDGET 300000UL
#define CORE_STEPS_PER_MAX_STEP 4.0
#define CORE_MAX_STEPS_PER_DOSTEP 1e7

/* Mode transitions.  With tolerance_defined, the experiment tolerance (FMI 2
 * fmi2SetupExperiment, FMI 3 fmi3EnterInitializationMode) becomes rel_tol unless the
 * importer set rel_tol itself. */
Status core_enter_init(Instance *inst, double start_time, int tolerance_defined,
                       double tolerance);
Status core_exit_init(Instance *inst);   /* checks parameters; CS: -> MODE_STEP, ME: -> MODE_EVENT */

/* Co-Simulation step over [tc, tc + h]; the inputs are held, or follow their first
 * derivatives (core_set_input_derivatives).  In event mode (cs_event_mode) the step
 * stops at an event it may not handle itself (see Instance): the instance holds the
 * values at the event, before its update, event_pending is set and ST_OK returned.  If the model asks to terminate at an event
 * (ModelEventInfo.terminate), the step ends there: the instance holds the values at that
 * time, s.terminated is set, ST_DISCARD is returned and further steps are refused. */
Status core_do_step(Instance *inst, double tc, double h);

/* Co-Simulation event mode (cs_event_mode): Step Mode -> Event Mode, the event update
 * (core_event_update) and Event Mode -> Step Mode (the event indicators taken afresh). */
Status core_enter_event_mode_cs(Instance *inst);
Status core_enter_step_mode(Instance *inst);

/* First derivatives of continuous Real inputs (order[i] must be 1), with respect to the
 * current time (the start of the next communication step).  Co-Simulation only; in the
 * modes where an input can be set.  All or nothing: on an error nothing is changed. */
Status core_set_input_derivatives(Instance *inst, const char *fn, const unsigned int vr[],
                                  size_t n, const int order[], const double value[]);

/* Model Exchange primitives. */
Status core_set_time(Instance *inst, double t);
Status core_set_states(Instance *inst, const double x[], size_t nx);
Status core_get_states(Instance *inst, double x[], size_t nx);
Status core_get_derivatives(Instance *inst, double dx[], size_t nx);
Status core_get_event_indicators(Instance *inst, double z[], size_t nz);
Status core_get_nominals(Instance *inst, double x[], size_t nx);
/* Event update: fills info (next time event, flags). */
Status core_event_update(Instance *inst, ModelEventInfo *info);

/* Snapshots. */
Status core_get_snapshot(Instance *inst, void **state);
Status core_set_snapshot(Instance *inst, const void *state);
Status core_free_snapshot(Instance *inst, void **state);
size_t core_serialized_size(void);
Status core_serialize(Instance *inst, const void *state, unsigned char buf[], size_t size);
Status core_deserialize(Instance *inst, const unsigned char buf[], size_t size, void **state);

/* Recompute calculated values if inputs, states or parameters changed. */
void core_update(Instance *inst);

#endif
