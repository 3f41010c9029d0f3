/*
 * The FMU part GuidanceC (FMI 2.0, guidance_c.c) and GuidanceC3 (FMI 3.0, guidance_c3.c) share: the
 * instance's logging and modes, every get and set with its checks, the FMU state (copied, serialised)
 * and the step, on the law of guidance_law.c. The two adapters are thin layers that map their FMI
 * functions onto these.
 *
 * No FMI types here. A status is FMI 2.0's and FMI 3.0's value (OK 0, Warning 1, Error 3); an
 * adapter's instance struct begins with a gc_fmu (so a pointer to it is a gc_fmu pointer) and its
 * gc_fmi says what differs: names in messages, value references, the logger. Functions taking `fn`
 * name that FMI function in their messages; a NULL instance is fmi*Error.
 */
#ifndef GC_FMU_H
#define GC_FMU_H

#include <stddef.h>

#include "guidance_law.h"

enum { GC_OK = 0, GC_WARNING = 1, GC_ERROR = 3 };
typedef enum { GC_INSTANTIATED = 0, GC_INIT = 1, GC_STEPPING = 2, GC_TERMINATED = 3 } gc_mode;
enum { GC_CAT_EVENTS = 0, GC_CAT_WARNING = 1, GC_CAT_ERROR = 2, GC_CAT_ALL = 3, GC_N_CATEGORIES = 4 };
typedef enum { GC_REAL = 0, GC_INTEGER = 1, GC_BOOLEAN = 2 } gc_type;
/* an FMI 2.0 Boolean is an int, an FMI 3.0 Boolean a bool */
typedef enum { GC_BOOLEAN_INT, GC_BOOLEAN_BOOL } gc_boolean_layout;

struct gc_fmu;

/* what one FMI version does its own way */
typedef struct {
    const char *prefix;     /* "fmi2" / "fmi3": other functions named in messages */
    const char *model;      /* model name in messages */
    const char *token;      /* "GUID" / "token" in messages */
    const char *state;      /* "FMUstate" / "FMUState": the FMU state argument as the standard spells it */
    unsigned int serial_magic; /* first word of a serialised FMU state */
    unsigned int first[3];  /* value reference of each gc_type's first variable (indexed by gc_type) */
    long time_vr;           /* value reference of the time variable (get only), -1 if none */
    const char *const *type_names; /* named in "no <type> variable has ..." (NULL: "no variable of this type") */
    gc_boolean_layout booleans;
    /* hand a message to the importer's logger */
    void (*emit)(const struct gc_fmu *m, int status, const char *category, const char *message);
} gc_fmi;

typedef struct gc_fmu {
    const gc_fmi *fmi;
    int logging_on;
    int categories[GC_N_CATEGORIES];
    gc_state s;
} gc_fmu;

/* errors and warnings always reach the importer, OK messages when logging is on for their category */
void gc_log(const gc_fmu *m, int status, int category, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
#define GC_FAIL(m, ...) (gc_log((m), GC_ERROR, GC_CAT_ERROR, __VA_ARGS__), GC_ERROR)

/* instantiation: checks on the probe (an instance not allocated yet, only fmi and the logger set), then
 * the start values of a new instance */
int gc_name_ok(const gc_fmu *probe, const char *fn, const char *instance_name);
int gc_token_ok(const gc_fmu *probe, const char *fn, const char *what, const char *token);
void gc_initialize(gc_fmu *m, const gc_fmi *fmi, int logging_on);

int gc_set_debug_logging(gc_fmu *m, const char *fn, int logging_on, size_t n_categories,
                         const char *const categories[]);
int gc_exit_initialization_mode(gc_fmu *m, const char *fn);
int gc_terminate(gc_fmu *m, const char *fn);
int gc_reset(gc_fmu *m);
/* the commands for the inputs at t, then time t + h */
int gc_do_step(gc_fmu *m, const char *fn, double t, double h);

/* a get or set of variables of one type: values are doubles (GC_REAL), ints (GC_INTEGER) or the layout's
 * Booleans; n_values is FMI 3.0's count of values (one per reference: the variables are scalars), FMI 2.0
 * passes nvr. A set checks every value first: either all are taken or none. */
int gc_get(gc_fmu *m, const char *fn, gc_type type, const unsigned int vr[], size_t nvr, void *values,
           size_t n_values);
int gc_set(gc_fmu *m, const char *fn, gc_type type, const unsigned int vr[], size_t nvr, const void *values,
           size_t n_values);

/* FMU states are gc_state copies (malloc'ed; serialised behind a header with the GUID) */
int gc_get_state(gc_fmu *m, const char *fn, void **state);
int gc_set_state(gc_fmu *m, const char *fn, const void *state);
int gc_free_state(gc_fmu *m, void **state);
int gc_serialized_state_size(gc_fmu *m, const char *fn, size_t *size);
int gc_serialize_state(gc_fmu *m, const char *fn, const void *state, void *buffer, size_t size);
int gc_deserialize_state(gc_fmu *m, const char *fn, const void *buffer, size_t size, void **state);

#endif
