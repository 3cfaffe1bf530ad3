/*
 * FMI 1.0 onto the core (core.h): what the Co-Simulation (fmi1_cs_glue.c) and Model
 * Exchange (fmi1_me_glue.c) builds share.  An FMI 1.0 binary offers one interface; its
 * functions carry the model identifier as prefix (FMI 1.0: "<modelIdentifier>_fmiDoStep"),
 * exported from this library (the types of fmi1Functions.h, shipped with fmpy).
 */
#ifndef FMI1_GLUE_H
#define FMI1_GLUE_H

#include <stddef.h>  /* size_t, which fmi1Functions.h uses without including it */

#include "fmi1Functions.h"
#include "core.h"
#include "model_vars.h"  /* MODEL_ID_TOKEN: the FMI 1.0 glue is compiled for each model */

#define FMI1_CAT2(a, b) a##_##b
#define FMI1_CAT(a, b) FMI1_CAT2(a, b)
/* FMI1(fmiDoStep) -> <MODEL_ID_TOKEN>_fmiDoStep */
#define FMI1(name) FMI1_CAT(MODEL_ID_TOKEN, name)

#if defined(__GNUC__)
#define FMI1_EXPORT __attribute__((visibility("default")))
#else
#define FMI1_EXPORT
#endif

typedef struct {
    Instance core;              /* first member: Instance* and Fmi1Instance* convert */
    fmi1CallbackFunctions cb;
} Fmi1Instance;

/* A new instance (NULL, with the reason logged through functions.logger, if the GUID is
 * not this model's or memory is short). */
Fmi1Instance *fmi1_instantiate(const char *function, fmi1String instanceName, fmi1String GUID,
                               fmi1CallbackFunctions functions, fmi1Boolean loggingOn,
                               Kind kind);
void fmi1_free(Fmi1Instance *c);

#endif
