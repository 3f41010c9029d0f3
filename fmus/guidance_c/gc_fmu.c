/*
 * The FMU part both C guidance FMUs share (see gc_fmu.h). No global state, no allocation except the
 * FMU states of gc_get_state / gc_deserialize_state; errors return GC_ERROR with a message naming
 * the function and the variable, and the instance stays usable.
 */
#include <math.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "gc_fmu.h"

static const char *const CATEGORY_NAMES[GC_N_CATEGORIES] = {"logEvents", "logStatusWarning", "logStatusError",
                                                            "logAll"};
static const unsigned int COUNT[3] = {GC_NR, GC_NI, GC_NB}; /* variables of each gc_type */

/* ----------------------------------------------------------------------------------------------
 * logging
 * -------------------------------------------------------------------------------------------- */
void gc_log(const gc_fmu *m, int status, int category, const char *fmt, ...) {
    char text[1024];
    va_list ap;
    if (m == NULL) return;
    if (status < GC_WARNING && !(m->logging_on && (m->categories[category] || m->categories[GC_CAT_ALL]))) return;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    m->fmi->emit(m, status, CATEGORY_NAMES[category], text);
}

/* the law (guidance_law.c) reports through the instance's logger */
static void gc_report_to_log(void *context, int is_error, const char *message) {
    const gc_fmu *m = (const gc_fmu *)context;
    if (is_error) gc_log(m, GC_ERROR, GC_CAT_ERROR, "%s", message);
    else gc_log(m, GC_OK, GC_CAT_EVENTS, "%s", message);
}

int gc_set_debug_logging(gc_fmu *m, const char *fn, int logging_on, size_t n_categories,
                         const char *const categories[]) {
    size_t j;
    int k;
    if (m == NULL) return GC_ERROR;
    m->logging_on = logging_on ? 1 : 0;
    if (n_categories == 0) {
        for (k = 0; k < GC_N_CATEGORIES; k++) m->categories[k] = m->logging_on;
        return GC_OK;
    }
    if (categories == NULL) return GC_FAIL(m, "%s: categories is NULL", fn);
    for (j = 0; j < n_categories; j++) {
        int found = 0;
        for (k = 0; k < GC_N_CATEGORIES; k++) {
            if (categories[j] != NULL && strcmp(categories[j], CATEGORY_NAMES[k]) == 0) {
                m->categories[k] = m->logging_on;
                found = 1;
            }
        }
        if (!found)
            return GC_FAIL(m, "%s: unknown log category '%s'", fn, categories[j] ? categories[j] : "(null)");
    }
    return GC_OK;
}

/* ----------------------------------------------------------------------------------------------
 * instantiation and modes
 * -------------------------------------------------------------------------------------------- */
int gc_name_ok(const gc_fmu *probe, const char *fn, const char *instance_name) {
    if (instance_name != NULL && instance_name[0] != '\0') return 1;
    gc_log(probe, GC_ERROR, GC_CAT_ERROR, "%s: instanceName must be a non-empty string", fn);
    return 0;
}

int gc_token_ok(const gc_fmu *probe, const char *fn, const char *what, const char *token) {
    if (token != NULL && strcmp(token, GC_GUID) == 0) return 1;
    gc_log(probe, GC_ERROR, GC_CAT_ERROR, "%s: %s %s does not match this binary's %s", fn, what,
           token ? token : "(null)", GC_GUID);
    return 0;
}

void gc_initialize(gc_fmu *m, const gc_fmi *fmi, int logging_on) {
    int k;
    m->fmi = fmi;
    m->logging_on = logging_on ? 1 : 0;
    for (k = 0; k < GC_N_CATEGORIES; k++) m->categories[k] = m->logging_on;
    gc_defaults(&m->s);
    gc_reset_latches(&m->s);
}

/* in initialisation mode the outputs follow the inputs (latches start afresh; no event messages:
 * they are reported once, when initialisation mode is left) */
static void gc_refresh_init(gc_fmu *m) {
    if (m->s.mode == GC_INIT) {
        int logging_on = m->logging_on;
        m->logging_on = 0;
        gc_reset_latches(&m->s);
        gc_law(&m->s, gc_report_to_log, m);
        m->logging_on = logging_on;
    }
}

int gc_exit_initialization_mode(gc_fmu *m, const char *fn) {
    if (m == NULL) return GC_ERROR;
    if (m->s.mode != GC_INIT) return GC_FAIL(m, "%s: not in initialization mode", fn);
    if (gc_check_parameters(&m->s, gc_report_to_log, m)) return GC_ERROR;
    gc_reset_latches(&m->s);
    gc_law(&m->s, gc_report_to_log, m);
    m->s.mode = GC_STEPPING;
    return GC_OK;
}

int gc_terminate(gc_fmu *m, const char *fn) {
    if (m == NULL) return GC_ERROR;
    if (m->s.mode != GC_STEPPING) return GC_FAIL(m, "%s: not in step mode", fn);
    m->s.mode = GC_TERMINATED;
    return GC_OK;
}

int gc_reset(gc_fmu *m) {
    if (m == NULL) return GC_ERROR;
    gc_defaults(&m->s);
    gc_reset_latches(&m->s);
    return GC_OK;
}

int gc_do_step(gc_fmu *m, const char *fn, double t, double h) {
    if (m == NULL) return GC_ERROR;
    if (m->s.mode != GC_STEPPING)
        return GC_FAIL(m, "%s: not in step mode (call %sExitInitializationMode)", fn, m->fmi->prefix);
    if (!isfinite(t) || !(h > 0.0) || !isfinite(h))
        return GC_FAIL(m, "%s: invalid step t = %g, h = %g (need finite t, h > 0)", fn, t, h);
    m->s.time = t; /* the commands are for the inputs at t */
    gc_law(&m->s, gc_report_to_log, m);
    m->s.time = t + h;
    return GC_OK;
}

/* ----------------------------------------------------------------------------------------------
 * get / set
 * -------------------------------------------------------------------------------------------- */
/* the arrays of a get or set with nvr > 0 usable? (logged if not) */
static int gc_arrays_ok(const gc_fmu *m, const char *fn, const unsigned int vr[], size_t nvr, const void *values,
                        size_t n_values) {
    if (vr == NULL || values == NULL) {
        gc_log(m, GC_ERROR, GC_CAT_ERROR, "%s: NULL array", fn);
        return 0;
    }
    if (n_values != nvr) {
        gc_log(m, GC_ERROR, GC_CAT_ERROR, "%s: nValues = %zu, expected %zu (scalars)", fn, n_values, nvr);
        return 0;
    }
    return 1;
}

/* the index of value reference vr among the variables of a type, or -1 (logged) */
static long gc_index(const gc_fmu *m, const char *fn, gc_type type, unsigned int vr) {
    unsigned int first = m->fmi->first[type];
    if (vr >= first && vr - first < COUNT[type]) return (long)(vr - first);
    if (m->fmi->type_names != NULL)
        gc_log(m, GC_ERROR, GC_CAT_ERROR, "%s: no %s variable has value reference %u", fn, m->fmi->type_names[type],
               vr);
    else
        gc_log(m, GC_ERROR, GC_CAT_ERROR, "%s: no variable of this type has value reference %u", fn, vr);
    return -1;
}

/* may a variable of this causality be set in the current mode? */
static int gc_settable(const gc_fmu *m, const char *fn, const char *name, int causality) {
    int mode = m->s.mode;
    if (causality == GC_OUTPUT) {
        gc_log(m, GC_ERROR, GC_CAT_ERROR, "%s: %s is an output and cannot be set", fn, name);
        return 0;
    }
    if (causality == GC_PARAMETER && mode != GC_INSTANTIATED && mode != GC_INIT) {
        gc_log(m, GC_ERROR, GC_CAT_ERROR, "%s: %s is a fixed parameter: set it before %sExitInitializationMode", fn,
               name, m->fmi->prefix);
        return 0;
    }
    if (mode == GC_TERMINATED) {
        gc_log(m, GC_ERROR, GC_CAT_ERROR, "%s: %s cannot be set after %sTerminate", fn, name, m->fmi->prefix);
        return 0;
    }
    return 1;
}

/* value j of a get's array (FMI type: double, int, the layout's Boolean) = the variable k of a type */
static void gc_store(const gc_fmu *m, gc_type type, void *values, size_t j, long k) {
    if (type == GC_REAL) ((double *)values)[j] = m->s.r[k];
    else if (type == GC_INTEGER) ((int *)values)[j] = m->s.i[k];
    else if (m->fmi->booleans == GC_BOOLEAN_BOOL) ((bool *)values)[j] = m->s.b[k] != 0;
    else ((int *)values)[j] = m->s.b[k];
}

int gc_get(gc_fmu *m, const char *fn, gc_type type, const unsigned int vr[], size_t nvr, void *values,
           size_t n_values) {
    size_t j;
    if (m == NULL) return GC_ERROR;
    if (nvr == 0) return GC_OK;
    if (!gc_arrays_ok(m, fn, vr, nvr, values, n_values)) return GC_ERROR;
    gc_refresh_init(m);
    for (j = 0; j < nvr; j++) {
        long k;
        if (type == GC_REAL && m->fmi->time_vr >= 0 && vr[j] == (unsigned long)m->fmi->time_vr) {
            ((double *)values)[j] = m->s.time;
            continue;
        }
        k = gc_index(m, fn, type, vr[j]);
        if (k < 0) return GC_ERROR;
        gc_store(m, type, values, j, k);
    }
    return GC_OK;
}

/* may value j of a set's array be taken for variable k of a type? (logged if not) */
static int gc_value_ok(const gc_fmu *m, const char *fn, gc_type type, const void *values, size_t j, long k) {
    if (type == GC_REAL) {
        double value = ((const double *)values)[j];
        if (!gc_settable(m, fn, GC_REAL_NAMES[k], GC_REAL_CAUSALITY[k])) return 0;
        if (!isfinite(value)) {
            gc_log(m, GC_ERROR, GC_CAT_ERROR, "%s: %s = %g is not finite (value rejected, %s keeps %.17g)", fn,
                   GC_REAL_NAMES[k], value, GC_REAL_NAMES[k], m->s.r[k]);
            return 0;
        }
        if (value < GC_REAL_MIN[k] || value > GC_REAL_MAX[k]) {
            gc_log(m, GC_ERROR, GC_CAT_ERROR, "%s: %s = %.17g is outside [%.17g, %.17g] %s (value rejected)", fn,
                   GC_REAL_NAMES[k], value, GC_REAL_MIN[k], GC_REAL_MAX[k], GC_REAL_UNITS[k]);
            return 0;
        }
        return 1;
    }
    if (type == GC_INTEGER) {
        int value = ((const int *)values)[j];
        if (!gc_settable(m, fn, GC_INTEGER_NAMES[k], GC_INTEGER_CAUSALITY[k])) return 0;
        if (k == GC_I_table_n && (value < 2 || value > GC_N)) {
            gc_log(m, GC_ERROR, GC_CAT_ERROR, "%s: table_n = %d must be in [2, %d]", fn, value, GC_N);
            return 0;
        }
        return 1;
    }
    return gc_settable(m, fn, GC_BOOLEAN_NAMES[k], GC_BOOLEAN_CAUSALITY[k]);
}

/* the variable k of a type = value j of a set's array */
static void gc_take(gc_fmu *m, gc_type type, const void *values, size_t j, long k) {
    if (type == GC_REAL) m->s.r[k] = ((const double *)values)[j];
    else if (type == GC_INTEGER) m->s.i[k] = ((const int *)values)[j];
    else if (m->fmi->booleans == GC_BOOLEAN_BOOL) m->s.b[k] = ((const bool *)values)[j] ? 1 : 0;
    else m->s.b[k] = ((const int *)values)[j] ? 1 : 0;
}

int gc_set(gc_fmu *m, const char *fn, gc_type type, const unsigned int vr[], size_t nvr, const void *values,
           size_t n_values) {
    size_t j;
    if (m == NULL) return GC_ERROR;
    if (nvr == 0) return GC_OK;
    if (!gc_arrays_ok(m, fn, vr, nvr, values, n_values)) return GC_ERROR;
    for (j = 0; j < nvr; j++) { /* check all first: either every value is taken or none */
        long k = gc_index(m, fn, type, vr[j]);
        if (k < 0 || !gc_value_ok(m, fn, type, values, j, k)) return GC_ERROR;
    }
    for (j = 0; j < nvr; j++) gc_take(m, type, values, j, (long)(vr[j] - m->fmi->first[type]));
    return GC_OK;
}

/* ----------------------------------------------------------------------------------------------
 * FMU state (plain data: copied, serialised behind a header)
 * -------------------------------------------------------------------------------------------- */
typedef struct {
    unsigned int magic;
    unsigned int size;
    char guid[64];
} gc_serial_header;

int gc_get_state(gc_fmu *m, const char *fn, void **state) {
    gc_state *copy;
    if (m == NULL) return GC_ERROR;
    if (state == NULL) return GC_FAIL(m, "%s: %s is NULL", fn, m->fmi->state);
    copy = (gc_state *)*state;
    if (copy == NULL) {
        copy = (gc_state *)calloc(1, sizeof *copy);
        if (copy == NULL) return GC_FAIL(m, "%s: out of memory", fn);
    }
    memcpy(copy, &m->s, sizeof *copy);
    *state = copy;
    return GC_OK;
}

int gc_set_state(gc_fmu *m, const char *fn, const void *state) {
    if (m == NULL) return GC_ERROR;
    if (state == NULL) return GC_FAIL(m, "%s: %s is NULL", fn, m->fmi->state);
    memcpy(&m->s, state, sizeof m->s);
    return GC_OK;
}

int gc_free_state(gc_fmu *m, void **state) {
    if (m == NULL) return GC_ERROR;
    if (state == NULL) return GC_OK;
    free(*state);
    *state = NULL;
    return GC_OK;
}

int gc_serialized_state_size(gc_fmu *m, const char *fn, size_t *size) {
    if (m == NULL) return GC_ERROR;
    if (size == NULL) return GC_FAIL(m, "%s: size is NULL", fn);
    *size = sizeof(gc_serial_header) + sizeof(gc_state);
    return GC_OK;
}

int gc_serialize_state(gc_fmu *m, const char *fn, const void *state, void *buffer, size_t size) {
    gc_serial_header hdr;
    if (m == NULL) return GC_ERROR;
    if (state == NULL || buffer == NULL) return GC_FAIL(m, "%s: NULL argument", fn);
    if (size < sizeof hdr + sizeof(gc_state))
        return GC_FAIL(m, "%s: buffer of %zu bytes is too small (%zu needed)", fn, size, sizeof hdr + sizeof(gc_state));
    memset(&hdr, 0, sizeof hdr);
    hdr.magic = m->fmi->serial_magic;
    hdr.size = (unsigned int)sizeof(gc_state);
    strncpy(hdr.guid, GC_GUID, sizeof hdr.guid - 1);
    memcpy(buffer, &hdr, sizeof hdr);
    memcpy((unsigned char *)buffer + sizeof hdr, state, sizeof(gc_state));
    return GC_OK;
}

int gc_deserialize_state(gc_fmu *m, const char *fn, const void *buffer, size_t size, void **state) {
    gc_serial_header hdr;
    gc_state *copy;
    if (m == NULL) return GC_ERROR;
    if (buffer == NULL || state == NULL) return GC_FAIL(m, "%s: NULL argument", fn);
    if (size != sizeof hdr + sizeof(gc_state))
        return GC_FAIL(m, "%s: %zu bytes is not a %s state (%zu expected)", fn, size, m->fmi->model,
                       sizeof hdr + sizeof(gc_state));
    memcpy(&hdr, buffer, sizeof hdr);
    if (hdr.magic != m->fmi->serial_magic || hdr.size != sizeof(gc_state) ||
        strncmp(hdr.guid, GC_GUID, sizeof hdr.guid) != 0)
        return GC_FAIL(m, "%s: not a state of this %s build (%s %s)", fn, m->fmi->model, m->fmi->token, GC_GUID);
    copy = (gc_state *)calloc(1, sizeof *copy);
    if (copy == NULL) return GC_FAIL(m, "%s: out of memory", fn);
    memcpy(copy, (const unsigned char *)buffer + sizeof hdr, sizeof *copy);
    if (*state != NULL) free(*state);
    *state = copy;
    return GC_OK;
}
