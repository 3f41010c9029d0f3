/* The part of the plain C FMI hosts that does not depend on the FMI version: the command line, loading
 * an extracted FMU, value references, the Jacobi connections, the communication loop and the output.
 * Included once by each front end -- host.c (FMI 2.0) and host3.c (FMI 3.0) -- after it has defined
 *
 *   HOST_NAME        the program's name in messages ("host", "host3")
 *   HOST_PLATFORM    the binaries/ folder of the platform ("linux64", "x86_64-linux")
 *   HOST_TOKEN       the modelDescription attribute holding the GUID ("guid", "instantiationToken")
 *   HOST_REAL_ALIAS  reference prefixes that also mean Real, besides 'r' ("" or "f")
 *   HOST_STATUS_COUNT  how many statuses the version has (their names as FMI 2.0 orders them)
 *   FmiApi           the struct of the FMI functions it calls;
 *
 * and defines the fmi_* functions declared below. So each host still builds from its one .c file:
 *   cc -O2 -I<fmpy>/c-code -o host host.c -ldl
 * (The usage is in the header of host.c.)
 */
#ifndef HOST_CORE_H
#define HOST_CORE_H

#include <dlfcn.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAX_FMUS 8
#define MAX_REFS 256

typedef struct {
    const char* name;
    char dir[PATH_MAX];
    char id[256];
    char guid[256];
    void* lib;
    void* instance; /* fmi2Component / fmi3Instance */
    FmiApi fmi;
} Fmu;

typedef struct {
    int fmu;
    char type; /* 'r' (Real, Float64), 'i' (Integer, Int32), 'b' (Boolean) */
    unsigned int vr;
    const char* text;
} Ref;

static Fmu fmus[MAX_FMUS];
static int n_fmus = 0;

/* -- what the front end does with its FMI version ---------------------------------------------- */
/* f->fmi from f->lib (with sym) */
static void fmi_bind(Fmu* f);
/* f->instance (on NULL: instantiate_failed); FMI 2.0 also sets up the experiment at t0 */
static void fmi_instantiate(Fmu* f, int logging_on, double t0);
static void fmi_enter_initialization(Fmu* f, double t0);
static void fmi_exit_initialization(Fmu* f);
static double fmi_get(Fmu* f, char type, unsigned int vr);
static void fmi_set(Fmu* f, char type, unsigned int vr, double value);
/* one communication step; 1 when the FMU asks to end the run */
static int fmi_do_step(Fmu* f, double t, double h);
/* terminate and free the instance */
static void fmi_terminate(Fmu* f);

/* -- helpers for both --------------------------------------------------------------------------- */
static const char* status_name(int s)
{
    static const char* names[] = {"OK", "Warning", "Discard", "Error", "Fatal", "Pending"};
    return (s >= 0 && s < HOST_STATUS_COUNT) ? names[s] : "?";
}

static void die(const char* message, const char* detail)
{
    fprintf(stderr, HOST_NAME ": %s%s%s\n", message, detail ? ": " : "", detail ? detail : "");
    exit(1);
}

/* an FMI call failed (status above Warning): say so and exit 2 + status */
static void check(int s, const char* call, const Fmu* f)
{
    if (s > 1) {
        fprintf(stderr, HOST_NAME ": %s(%s) returned %s\n", call, f->name, status_name(s));
        printf("FAILED %s %s %s\n", call, f->name, status_name(s));
        exit(2 + s);
    }
}

static void instantiate_failed(const char* call, const Fmu* f)
{
    printf("FAILED %s %s\n", call, f->name);
    fprintf(stderr, HOST_NAME ": %s(%s) returned NULL\n", call, f->name);
    exit(1);
}

static void* sym(Fmu* f, const char* name)
{
    void* p = dlsym(f->lib, name);
    if (!p) die("missing FMI function", name);
    return p;
}

/* Read attribute `key="..."` from DIR/modelDescription.xml (first occurrence). */
static void md_attribute(const char* dir, const char* key, char* out, size_t n)
{
    char path[PATH_MAX + 32], pattern[64];
    FILE* f;
    long size;
    char *text, *p, *end;
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    f = fopen(path, "rb");
    if (!f) die("cannot open", path);
    fseek(f, 0, SEEK_END);
    size = ftell(f);
    fseek(f, 0, SEEK_SET);
    text = calloc(1, (size_t)size + 1);
    if (fread(text, 1, (size_t)size, f) != (size_t)size) die("cannot read", path);
    fclose(f);
    snprintf(pattern, sizeof pattern, " %s=\"", key);
    p = strstr(text, pattern);
    if (!p) die("attribute not found in modelDescription.xml", key);
    p += strlen(pattern);
    end = strchr(p, '"');
    snprintf(out, n, "%.*s", (int)(end - p), p);
    free(text);
}

static void load(Fmu* f)
{
    char path[PATH_MAX + 300];
    snprintf(path, sizeof path, "%s/binaries/" HOST_PLATFORM "/%s.so", f->dir, f->id);
    f->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!f->lib) die("dlopen failed", dlerror());
    fmi_bind(f);
}

static Ref parse_ref(const char* text)
{
    Ref r;
    const char* dot = strrchr(text, '.');
    const char* num;
    int i;
    if (!dot) die("bad reference (expected NAME.VR)", text);
    r.fmu = -1;
    for (i = 0; i < n_fmus; i++)
        if (strlen(fmus[i].name) == (size_t)(dot - text) && strncmp(fmus[i].name, text, dot - text) == 0)
            r.fmu = i;
    if (r.fmu < 0) die("unknown FMU name in reference", text);
    num = dot + 1;
    r.type = 'r';
    if (*num != '\0' && strchr(HOST_REAL_ALIAS, *num)) num++;
    else if (*num == 'r' || *num == 'i' || *num == 'b') r.type = *num++;
    if (*num < '0' || *num > '9') die("bad value reference", text);
    r.vr = (unsigned int)strtoul(num, NULL, 10);
    r.text = text;
    return r;
}

static double get_value(const Ref* r) { return fmi_get(&fmus[r->fmu], r->type, r->vr); }
static void set_value(const Ref* r, double value) { fmi_set(&fmus[r->fmu], r->type, r->vr, value); }

/* -- the host ---------------------------------------------------------------------------------- */
int main(int argc, char** argv)
{
    static const char* set_text[MAX_REFS];
    static const char* get_text[MAX_REFS];
    static char* conn_text[MAX_REFS][2];
    static Ref gets[MAX_REFS], conn_src[MAX_REFS], conn_dst[MAX_REFS];
    static double conn_val[MAX_REFS];
    int n_set = 0, n_get = 0, n_conn = 0, steps = 10, logging_on = 0, stop = 0, i, k;
    double t0 = 0.0, h = 0.1, t;

    for (i = 1; i < argc; i++) {
        const char* a = argv[i];
        if (!strcmp(a, "--fmu") && i + 4 < argc) {
            Fmu* f;
            if (n_fmus == MAX_FMUS) die("too many FMUs", NULL);
            f = &fmus[n_fmus++];
            f->name = argv[++i];
            if (!realpath(argv[++i], f->dir)) die("no such FMU directory", argv[i]);
            snprintf(f->id, sizeof f->id, "%s", argv[++i]);
            snprintf(f->guid, sizeof f->guid, "%s", argv[++i]);
        } else if (!strcmp(a, "--set") && i + 1 < argc && n_set < MAX_REFS) {
            set_text[n_set++] = argv[++i];
        } else if (!strcmp(a, "--get") && i + 1 < argc && n_get < MAX_REFS) {
            get_text[n_get++] = argv[++i];
        } else if (!strcmp(a, "--connect") && i + 1 < argc && n_conn < MAX_REFS) {
            char* s = strdup(argv[++i]);
            char* colon = strchr(s, ':');
            if (!colon) die("bad --connect (expected SRC:DST)", s);
            *colon = 0;
            conn_text[n_conn][0] = s;
            conn_text[n_conn++][1] = colon + 1;
        } else if (!strcmp(a, "--connections") && i + 1 < argc) {
            char line[1024], src[512], dst[512];
            FILE* f = fopen(argv[++i], "r");
            if (!f) die("cannot open connections file", argv[i]);
            while (fgets(line, sizeof line, f)) {
                char* hash = strchr(line, '#');
                if (hash) *hash = 0;
                if (sscanf(line, "%511s %511s", src, dst) == 2 && n_conn < MAX_REFS) {
                    conn_text[n_conn][0] = strdup(src);
                    conn_text[n_conn++][1] = strdup(dst);
                }
            }
            fclose(f);
        } else if (!strcmp(a, "--start") && i + 1 < argc) {
            t0 = strtod(argv[++i], NULL);
        } else if (!strcmp(a, "--step") && i + 1 < argc) {
            h = strtod(argv[++i], NULL);
        } else if (!strcmp(a, "--steps") && i + 1 < argc) {
            steps = atoi(argv[++i]);
        } else if (!strcmp(a, "--log")) {
            logging_on = 1;
        } else {
            die("unknown or incomplete argument (see the header of host.c)", a);
        }
    }
    if (n_fmus == 0) die("no --fmu given", NULL);

    for (k = 0; k < n_fmus; k++) {
        Fmu* f = &fmus[k];
        if (!strcmp(f->id, "-")) md_attribute(f->dir, "modelIdentifier", f->id, sizeof f->id);
        if (!strcmp(f->guid, "-")) md_attribute(f->dir, HOST_TOKEN, f->guid, sizeof f->guid);
        load(f);
        fmi_instantiate(f, logging_on, t0);
    }
    for (i = 0; i < n_set; i++) {
        char* copy = strdup(set_text[i]);
        char* eq = strchr(copy, '=');
        Ref r;
        if (!eq) die("bad --set (expected REF=VALUE)", copy);
        *eq = 0;
        r = parse_ref(copy);
        set_value(&r, strtod(eq + 1, NULL));
    }
    for (i = 0; i < n_get; i++) gets[i] = parse_ref(get_text[i]);
    for (i = 0; i < n_conn; i++) {
        conn_src[i] = parse_ref(conn_text[i][0]);
        conn_dst[i] = parse_ref(conn_text[i][1]);
    }
    for (k = 0; k < n_fmus; k++) fmi_enter_initialization(&fmus[k], t0);
    for (i = 0; i < n_conn; i++) conn_val[i] = get_value(&conn_src[i]);
    for (i = 0; i < n_conn; i++) set_value(&conn_dst[i], conn_val[i]);
    for (k = 0; k < n_fmus; k++) fmi_exit_initialization(&fmus[k]);

    printf("time");
    for (i = 0; i < n_get; i++) printf(" %s", gets[i].text);
    printf("\n");
    t = t0;
    for (k = 0; k <= steps; k++) {
        printf("%.17g", t);
        for (i = 0; i < n_get; i++) printf(" %.17g", get_value(&gets[i]));
        printf("\n");
        if (k == steps) break;
        for (i = 0; i < n_conn; i++) conn_val[i] = get_value(&conn_src[i]);
        for (i = 0; i < n_conn; i++) set_value(&conn_dst[i], conn_val[i]);
        for (i = 0; i < n_fmus; i++) stop |= fmi_do_step(&fmus[i], t, h);
        t = t0 + (k + 1) * h;
        if (stop) steps = k + 1; /* print this row, then end */
    }
    fflush(stdout);
    for (k = 0; k < n_fmus; k++) fmi_terminate(&fmus[k]);
    printf("DONE\n");
    return 0;
}

#endif
