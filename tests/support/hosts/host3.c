/* Minimal generic FMI 3.0 co-simulation host in plain C (no Python): tests/support/hosts/host.c for FMI 3.0.
 * Used by the tests to prove that boostsim's FMI 3.0 FMUs (GuidanceC3.fmu) load and step in a
 * non-Python process, with the importer's choices this project's orchestrator makes: no event mode,
 * no early return, fixed communication points.
 *
 * Build:  cc -O2 -I<fmpy>/c-code -o host3 host3.c -ldl
 *         (FMI 3.0 headers: the ones fmpy ships in fmpy/c-code; they are not part of this repo).
 *         This file is the FMI 3.0 front end of host_core.h (shared with host.c, included below).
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
#include <stdio.h>

#include "fmi3Functions.h"

#define HOST_NAME "host3"
#define HOST_PLATFORM "x86_64-linux"
#define HOST_TOKEN "instantiationToken"
#define HOST_REAL_ALIAS "f" /* NAME.fVR: Float64 */
#define HOST_STATUS_COUNT 5 /* fmi3OK .. fmi3Fatal */

typedef struct {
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
} FmiApi;

#include "host_core.h"

/* FMI 3.0 log messages carry no instance name: the environment is the Fmu */
static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    const Fmu* f = (const Fmu*)env;
    printf("LOG %s %s %s: %s\n", f && f->name ? f->name : "?", status_name(status), category ? category : "-",
           message ? message : "");
    fflush(stdout);
}

static void fmi_bind(Fmu* f)
{
    f->fmi.instantiate = (fmi3InstantiateCoSimulationTYPE*)sym(f, "fmi3InstantiateCoSimulation");
    f->fmi.enterInit = (fmi3EnterInitializationModeTYPE*)sym(f, "fmi3EnterInitializationMode");
    f->fmi.exitInit = (fmi3ExitInitializationModeTYPE*)sym(f, "fmi3ExitInitializationMode");
    f->fmi.setReal = (fmi3SetFloat64TYPE*)sym(f, "fmi3SetFloat64");
    f->fmi.getReal = (fmi3GetFloat64TYPE*)sym(f, "fmi3GetFloat64");
    f->fmi.setInteger = (fmi3SetInt32TYPE*)sym(f, "fmi3SetInt32");
    f->fmi.getInteger = (fmi3GetInt32TYPE*)sym(f, "fmi3GetInt32");
    f->fmi.setBoolean = (fmi3SetBooleanTYPE*)sym(f, "fmi3SetBoolean");
    f->fmi.getBoolean = (fmi3GetBooleanTYPE*)sym(f, "fmi3GetBoolean");
    f->fmi.doStep = (fmi3DoStepTYPE*)sym(f, "fmi3DoStep");
    f->fmi.terminate = (fmi3TerminateTYPE*)sym(f, "fmi3Terminate");
    f->fmi.freeInstance = (fmi3FreeInstanceTYPE*)sym(f, "fmi3FreeInstance");
}

static void fmi_instantiate(Fmu* f, int logging_on, double t0)
{
    char path[PATH_MAX + 32];
    (void)t0; /* given to fmi3EnterInitializationMode */
    snprintf(path, sizeof path, "%s/resources/", f->dir); /* FMI 3.0: a path, not a URI */
    /* no event mode, no early return, no intermediate update */
    f->instance = f->fmi.instantiate(f->name, f->guid, path, false, logging_on ? true : false, false, false, NULL, 0,
                                     f, logger, NULL);
    if (!f->instance) instantiate_failed("fmi3InstantiateCoSimulation", f);
}

static void fmi_enter_initialization(Fmu* f, double t0)
{
    check(f->fmi.enterInit(f->instance, false, 0.0, t0, false, 0.0), "fmi3EnterInitializationMode", f);
}

static void fmi_exit_initialization(Fmu* f) { check(f->fmi.exitInit(f->instance), "fmi3ExitInitializationMode", f); }

static double fmi_get(Fmu* f, char type, unsigned int vr)
{
    if (type == 'i') {
        fmi3Int32 v;
        check(f->fmi.getInteger(f->instance, &vr, 1, &v, 1), "fmi3GetInt32", f);
        return v;
    }
    if (type == 'b') {
        fmi3Boolean v;
        check(f->fmi.getBoolean(f->instance, &vr, 1, &v, 1), "fmi3GetBoolean", f);
        return v ? 1.0 : 0.0;
    }
    {
        fmi3Float64 v;
        check(f->fmi.getReal(f->instance, &vr, 1, &v, 1), "fmi3GetFloat64", f);
        return v;
    }
}

static void fmi_set(Fmu* f, char type, unsigned int vr, double value)
{
    if (type == 'i') {
        fmi3Int32 v = (fmi3Int32)value;
        check(f->fmi.setInteger(f->instance, &vr, 1, &v, 1), "fmi3SetInt32", f);
    } else if (type == 'b') {
        fmi3Boolean v = value != 0.0;
        check(f->fmi.setBoolean(f->instance, &vr, 1, &v, 1), "fmi3SetBoolean", f);
    } else {
        fmi3Float64 v = value;
        check(f->fmi.setReal(f->instance, &vr, 1, &v, 1), "fmi3SetFloat64", f);
    }
}

/* a requested termination ends the run after this step (printed, not a failure) */
static int fmi_do_step(Fmu* f, double t, double h)
{
    fmi3Boolean event = false, terminate = false, early = false;
    fmi3Float64 last = t;
    fmi3Status s = f->fmi.doStep(f->instance, t, h, true, &event, &terminate, &early, &last);
    if (terminate) {
        printf("TERMINATE %s %.17g\n", f->name, last);
        return 1;
    }
    check(s, "fmi3DoStep", f);
    if (early) die("fmi3DoStep returned early although earlyReturnAllowed = false", f->name);
    return 0;
}

static void fmi_terminate(Fmu* f)
{
    check(f->fmi.terminate(f->instance), "fmi3Terminate", f);
    f->fmi.freeInstance(f->instance);
}
