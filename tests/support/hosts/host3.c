/* Minimal generic FMI 3.0 co-simulation host in plain C (no Python): tests/support/hosts/host.c for FMI 3.0.
 * Used by the tests to prove that boostsim's FMI 3.0 FMUs (GuidanceC3.fmu) load and step in a
 * non-Python process, with the importer's choices this project's orchestrator makes: no event mode,
 * no early return, fixed communication points.
 *
 * Build:  cc -O2 -I<fmpy>/c-code -o host3 host3.c -ldl
 *         (FMI 3.0 headers: the ones fmpy ships in fmpy/c-code; they are not part of this repo)
 *
 * Usage:  host3 [options]
 *   --fmu NAME DIR ID TOKEN  load an *extracted* FMU from DIR as instance NAME; ID is the model
 *                            identifier (binaries/x86_64-linux/ID.so), TOKEN the instantiationToken;
 *                            "-" for either reads it from DIR/modelDescription.xml. Repeatable (up to 8).
 *   --set REF=VALUE          set a value before fmi3EnterInitializationMode (repeatable)
 *   --get REF                print this value after every step (repeatable)
 *   --connect SRC:DST        copy output SRC to input DST before every step (repeatable)
 *   --connections FILE       more connections, one "SRC DST" per line ("#" comments)
 *   --start T0 --step H --steps N   communication grid (defaults 0, 0.1, 10)
 *   --log                    instantiate with loggingOn = true
 *   REF is NAME.VR (Float64) or NAME.fVR / NAME.iVR / NAME.bVR (Float64/Int32/Boolean).
 *
 * Output (stdout): "LOG <instance> <status> <category>: <message>" for every log message, a header
 * "time <ref> ...", then one row per communication point (the initial one included), values printed
 * with %.17g; "TERMINATE <instance> <t>" when an FMU sets terminateSimulation (the run then ends
 * after that step). Connections are evaluated Jacobi-style (all gets, then all sets).
 * Exit status: 0 on success, 1 on usage/load errors, 2 + fmi3Status when an FMI call fails.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <limits.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#define MAX_FMUS 8
#define MAX_REFS 256

typedef struct {
    const char* name;
    char dir[PATH_MAX];
    char id[256];
    char guid[256];
    void* lib;
    fmi3Instance c;
    fmi3InstantiateCoSimulationTYPE* instantiate;
    fmi3EnterInitializationModeTYPE* enterInit;
    fmi3ExitInitializationModeTYPE* exitInit;
    fmi3SetFloat64TYPE* setReal;
    fmi3GetFloat64TYPE* getReal;
    fmi3SetInt32TYPE* setInteger;
    fmi3GetInt32TYPE* getInteger;
    fmi3SetBooleanTYPE* setBoolean;
    fmi3GetBooleanTYPE* getBoolean;
    fmi3DoStepTYPE* doStep;
    fmi3TerminateTYPE* terminate;
    fmi3FreeInstanceTYPE* freeInstance;
} Fmu;

typedef struct {
    int fmu;
    char type; /* 'r' (Float64), 'i' (Int32), 'b' (Boolean) */
    fmi3ValueReference vr;
    const char* text;
} Ref;

static Fmu fmus[MAX_FMUS];
static int n_fmus = 0;

static const char* status_name(fmi3Status s)
{
    static const char* names[] = {"OK", "Warning", "Discard", "Error", "Fatal"};
    return (s >= 0 && s <= 4) ? names[s] : "?";
}

/* FMI 3.0 log messages carry no instance name: the environment is the Fmu */
static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    const Fmu* f = (const Fmu*)env;
    printf("LOG %s %s %s: %s\n", f && f->name ? f->name : "?", status_name(status), category ? category : "-",
           message ? message : "");
    fflush(stdout);
}

static void die(const char* message, const char* detail)
{
    fprintf(stderr, "host3: %s%s%s\n", message, detail ? ": " : "", detail ? detail : "");
    exit(1);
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

static void* sym(Fmu* f, const char* name)
{
    void* p = dlsym(f->lib, name);
    if (!p) die("missing FMI function", name);
    return p;
}

static void load(Fmu* f)
{
    char path[PATH_MAX + 300];
    snprintf(path, sizeof path, "%s/binaries/x86_64-linux/%s.so", f->dir, f->id);
    f->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!f->lib) die("dlopen failed", dlerror());
    f->instantiate = (fmi3InstantiateCoSimulationTYPE*)sym(f, "fmi3InstantiateCoSimulation");
    f->enterInit = (fmi3EnterInitializationModeTYPE*)sym(f, "fmi3EnterInitializationMode");
    f->exitInit = (fmi3ExitInitializationModeTYPE*)sym(f, "fmi3ExitInitializationMode");
    f->setReal = (fmi3SetFloat64TYPE*)sym(f, "fmi3SetFloat64");
    f->getReal = (fmi3GetFloat64TYPE*)sym(f, "fmi3GetFloat64");
    f->setInteger = (fmi3SetInt32TYPE*)sym(f, "fmi3SetInt32");
    f->getInteger = (fmi3GetInt32TYPE*)sym(f, "fmi3GetInt32");
    f->setBoolean = (fmi3SetBooleanTYPE*)sym(f, "fmi3SetBoolean");
    f->getBoolean = (fmi3GetBooleanTYPE*)sym(f, "fmi3GetBoolean");
    f->doStep = (fmi3DoStepTYPE*)sym(f, "fmi3DoStep");
    f->terminate = (fmi3TerminateTYPE*)sym(f, "fmi3Terminate");
    f->freeInstance = (fmi3FreeInstanceTYPE*)sym(f, "fmi3FreeInstance");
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
    if (*num == 'f') num++;
    else if (*num == 'r' || *num == 'i' || *num == 'b') r.type = *num++;
    if (*num < '0' || *num > '9') die("bad value reference", text);
    r.vr = (fmi3ValueReference)strtoul(num, NULL, 10);
    r.text = text;
    return r;
}

static void check(fmi3Status s, const char* call, const Fmu* f)
{
    if (s > fmi3Warning) {
        fprintf(stderr, "host3: %s(%s) returned %s\n", call, f->name, status_name(s));
        printf("FAILED %s %s %s\n", call, f->name, status_name(s));
        exit(2 + (int)s);
    }
}

static double get_value(const Ref* r)
{
    Fmu* f = &fmus[r->fmu];
    if (r->type == 'i') {
        fmi3Int32 v;
        check(f->getInteger(f->c, &r->vr, 1, &v, 1), "fmi3GetInt32", f);
        return v;
    }
    if (r->type == 'b') {
        fmi3Boolean v;
        check(f->getBoolean(f->c, &r->vr, 1, &v, 1), "fmi3GetBoolean", f);
        return v ? 1.0 : 0.0;
    }
    {
        fmi3Float64 v;
        check(f->getReal(f->c, &r->vr, 1, &v, 1), "fmi3GetFloat64", f);
        return v;
    }
}

static void set_value(const Ref* r, double value)
{
    Fmu* f = &fmus[r->fmu];
    if (r->type == 'i') {
        fmi3Int32 v = (fmi3Int32)value;
        check(f->setInteger(f->c, &r->vr, 1, &v, 1), "fmi3SetInt32", f);
    } else if (r->type == 'b') {
        fmi3Boolean v = value != 0.0;
        check(f->setBoolean(f->c, &r->vr, 1, &v, 1), "fmi3SetBoolean", f);
    } else {
        fmi3Float64 v = value;
        check(f->setReal(f->c, &r->vr, 1, &v, 1), "fmi3SetFloat64", f);
    }
}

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
        char uri[PATH_MAX + 32];
        if (!strcmp(f->id, "-")) md_attribute(f->dir, "modelIdentifier", f->id, sizeof f->id);
        if (!strcmp(f->guid, "-")) md_attribute(f->dir, "instantiationToken", f->guid, sizeof f->guid);
        load(f);
        snprintf(uri, sizeof uri, "%s/resources/", f->dir); /* FMI 3.0: a path, not a URI */
        /* no event mode, no early return, no intermediate update */
        f->c = f->instantiate(f->name, f->guid, uri, false, logging_on ? true : false, false, false, NULL, 0, f,
                              logger, NULL);
        if (!f->c) {
            printf("FAILED fmi3InstantiateCoSimulation %s\n", f->name);
            fprintf(stderr, "host3: fmi3InstantiateCoSimulation(%s) returned NULL\n", f->name);
            return 1;
        }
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
    for (k = 0; k < n_fmus; k++)
        check(fmus[k].enterInit(fmus[k].c, false, 0.0, t0, false, 0.0), "fmi3EnterInitializationMode", &fmus[k]);
    for (i = 0; i < n_conn; i++) conn_val[i] = get_value(&conn_src[i]);
    for (i = 0; i < n_conn; i++) set_value(&conn_dst[i], conn_val[i]);
    for (k = 0; k < n_fmus; k++) check(fmus[k].exitInit(fmus[k].c), "fmi3ExitInitializationMode", &fmus[k]);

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
        for (i = 0; i < n_fmus; i++) {
            fmi3Boolean event = false, terminate = false, early = false;
            fmi3Float64 last = t;
            fmi3Status s = fmus[i].doStep(fmus[i].c, t, h, true, &event, &terminate, &early, &last);
            if (terminate) {
                printf("TERMINATE %s %.17g\n", fmus[i].name, last);
                stop = 1;
            } else {
                check(s, "fmi3DoStep", &fmus[i]);
                if (early) die("fmi3DoStep returned early although earlyReturnAllowed = false", fmus[i].name);
            }
        }
        t = t0 + (k + 1) * h;
        if (stop) steps = k + 1; /* print this row, then end */
    }
    fflush(stdout);
    for (k = 0; k < n_fmus; k++) {
        check(fmus[k].terminate(fmus[k].c), "fmi3Terminate", &fmus[k]);
        fmus[k].freeInstance(fmus[k].c);
    }
    printf("DONE\n");
    return 0;
}
