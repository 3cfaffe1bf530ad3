/*
 * What the glue (core.c, solver.c, fmi2_glue.c, fmi3_glue.c) knows of a model: the same
 * for every model, so that those files compile once for all of them.  The model's sizes,
 * flags, identity and variable table are data, defined by the generated model_vars.c
 * (MODEL_INFO and the MODEL_* tables); the struct Variables itself is defined by the
 * generated model_vars.h, which only the model's own files (model.c, model_vars.c and the
 * FMI 1.0 glue, whose exported names carry the model identifier) include.
 */
#ifndef MODEL_INFO_H
#define MODEL_INFO_H

#include <stddef.h>
#include <stdint.h>

/* Bytes of a String (with its NUL) or of a Binary: fmus/spec.py's TEXT_CAPACITY (the
 * generated model_vars.h checks that they agree). */
#define TEXT_CAPACITY 256

typedef struct { size_t size; unsigned char data[TEXT_CAPACITY]; } BinaryValue;

/* The first three keep their values (the plants' tables). */
typedef enum { VT_REAL, VT_INTEGER, VT_BOOLEAN, VT_FLOAT32, VT_INT8, VT_UINT8, VT_INT16,
               VT_UINT16, VT_UINT32, VT_INT64, VT_UINT64, VT_STRING, VT_BINARY } VarType;
typedef enum { CA_PARAMETER, CA_INPUT, CA_OUTPUT, CA_LOCAL, CA_INDEPENDENT } Causality;
typedef enum { VA_CONSTANT, VA_FIXED, VA_TUNABLE, VA_DISCRETE, VA_CONTINUOUS } Variability;

typedef struct {
    const char *name;
    unsigned int vr;
    VarType type;
    Causality causality;
    Variability variability;
    size_t offset;     /* offsetof(Variables, field) */
    int has_start;
    double start;
    double min, max;   /* checked on set */
    size_t count;      /* elements: 1, or the size of an FMI 3 array */
    const double *start_values;  /* an array's start values, else NULL */
    const char *start_text;      /* a String's start (Binary: its bytes) */
    size_t start_size;           /* bytes of a Binary's start */
} VarInfo;

/* The model's variables, one field per variable (defined in model_vars.h). */
typedef struct Variables Variables;

/* A model's sizes, flags and identity (model_vars.c defines MODEL_INFO). */
typedef struct {
    const char *identifier;      /* the modelIdentifier */
    const char *guid;            /* the GUID / instantiation token */
    int nx;                      /* continuous states (array elements counted) */
    int nz;                      /* event indicators */
    int nu;                      /* continuous Real inputs (input derivatives) */
    size_t n_vars;               /* rows of MODEL_VARS */
    unsigned int max_vr;         /* the largest value reference */
    int can_interpolate_inputs;  /* [model] flags of variables.toml */
    int pass_non_finite_outputs;
    int has_event_mode;          /* FMI 3 CS */
    int might_return_early;
    int refuses_event_mode;      /* test models */
    int has_arrays;
    size_t vars_size;            /* sizeof(Variables) */
    size_t vars_align;           /* its alignment */
    /* offsetof(Variables, field) of the fields every model has */
    size_t time_offset, rel_tol_offset, abs_tol_offset, max_step_offset;
    unsigned int rel_tol_vr;     /* value reference of rel_tol */
} ModelInfo;

extern const ModelInfo MODEL_INFO;
/* The tables of model_vars.c (their sizes: MODEL_INFO; an empty one has one element). */
extern const VarInfo MODEL_VARS[];
extern const int MODEL_VR_INDEX[];   /* vr -> index, -1 if none */
extern const size_t MODEL_X_OFFSET[];
extern const size_t MODEL_DX_OFFSET[];
extern const double MODEL_X_NOMINAL[];
extern const size_t MODEL_Z_OFFSET[];
extern const unsigned int MODEL_U_VR[];
extern const size_t MODEL_U_OFFSET[];

/* Filled by model_event_update. */
typedef struct {
    double next_event_time;  /* time of the next time event; INFINITY if none */
    int values_changed;      /* discrete variables changed */
    int states_changed;      /* continuous states were re-initialised */
    int terminate;           /* the model asks to terminate the simulation */
} ModelEventInfo;

/* The neutral model API (model_api.h says what each function does). */
int model_check(const Variables *v, char *msg, size_t len);
void model_initialize(Variables *v);
void model_calculate(Variables *v);
void model_event_update(Variables *v, ModelEventInfo *info);

#endif
