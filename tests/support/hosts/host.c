/* Minimal generic FMI 2.0 co-simulation host in plain C (no Python), used by the tests to prove
 * that boostsim's FMUs load and step in a non-Python process, and to couple several FMUs.
 *
 * Build:  cc -O2 -I<fmpy>/c-code -o host host.c -ldl
 *         (FMI 2.0 headers: the ones fmpy ships in fmpy/c-code; they are not part of this repo).
 *         This file is the FMI 2.0 front end; what does not depend on the FMI version is host_core.h,
 *         shared with host3.c (FMI 3.0) and included below.
 *
 * Usage:  host [options]
 *   --fmu NAME DIR ID GUID   load an *extracted* FMU from DIR as instance NAME; ID is the model
 *                            identifier (binaries/linux64/ID.so), GUID the guid; "-" for either
 *                            reads it from DIR/modelDescription.xml. Repeatable (up to 8 FMUs).
 *   --set REF=VALUE          set a value before fmi2EnterInitializationMode (repeatable)
 *   --get REF                print this value after every step (repeatable)
 *   --connect SRC:DST        copy output SRC to input DST before every step (repeatable)
 *   --connections FILE       more connections, one "SRC DST" per line ('#' comments)
 *   --start T0 --step H --steps N   communication grid (defaults 0, 0.1, 10)
 *   --log                    call fmi2Instantiate with loggingOn=fmi2True
 *   REF is NAME.VR (Real) or NAME.rVR / NAME.iVR / NAME.bVR (Real/Integer/Boolean).
 *
 * Output (stdout): "LOG <instance> <status> <category>: <message>" for every logger callback,
 * a header "time <ref> ...", then one row per communication point (the initial one included),
 * values printed with %.17g. Connections are evaluated Jacobi-style (all gets, then all sets).
 * Exit status: 0 on success, 1 on usage/load errors, 2 + fmi2Status when an FMI call fails.
 */
#define _GNU_SOURCE
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"

#define HOST_NAME "host"
#define HOST_PLATFORM "linux64"
#define HOST_TOKEN "guid"
#define HOST_REAL_ALIAS ""
#define HOST_STATUS_COUNT 6 /* fmi2OK .. fmi2Pending */

typedef struct {
    fmi2InstantiateTYPE* instantiate;
    fmi2SetupExperimentTYPE* setupExperiment;
    fmi2EnterInitializationModeTYPE* enterInit;
    fmi2ExitInitializationModeTYPE* exitInit;
    fmi2SetRealTYPE* setReal;
    fmi2GetRealTYPE* getReal;
    fmi2SetIntegerTYPE* setInteger;
    fmi2GetIntegerTYPE* getInteger;
    fmi2SetBooleanTYPE* setBoolean;
    fmi2GetBooleanTYPE* getBoolean;
    fmi2DoStepTYPE* doStep;
    fmi2TerminateTYPE* terminate;
    fmi2FreeInstanceTYPE* freeInstance;
} FmiApi;

#include "host_core.h"

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    char buffer[8192];
    va_list args;
    (void)env;
    va_start(args, message);
    vsnprintf(buffer, sizeof buffer, message ? message : "", args);
    va_end(args);
    printf("LOG %s %s %s: %s\n", instance ? instance : "?", status_name(status),
           category ? category : "-", buffer);
    fflush(stdout);
}

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static void fmi_bind(Fmu* f)
{
    f->fmi.instantiate = (fmi2InstantiateTYPE*)sym(f, "fmi2Instantiate");
    f->fmi.setupExperiment = (fmi2SetupExperimentTYPE*)sym(f, "fmi2SetupExperiment");
    f->fmi.enterInit = (fmi2EnterInitializationModeTYPE*)sym(f, "fmi2EnterInitializationMode");
    f->fmi.exitInit = (fmi2ExitInitializationModeTYPE*)sym(f, "fmi2ExitInitializationMode");
    f->fmi.setReal = (fmi2SetRealTYPE*)sym(f, "fmi2SetReal");
    f->fmi.getReal = (fmi2GetRealTYPE*)sym(f, "fmi2GetReal");
    f->fmi.setInteger = (fmi2SetIntegerTYPE*)sym(f, "fmi2SetInteger");
    f->fmi.getInteger = (fmi2GetIntegerTYPE*)sym(f, "fmi2GetInteger");
    f->fmi.setBoolean = (fmi2SetBooleanTYPE*)sym(f, "fmi2SetBoolean");
    f->fmi.getBoolean = (fmi2GetBooleanTYPE*)sym(f, "fmi2GetBoolean");
    f->fmi.doStep = (fmi2DoStepTYPE*)sym(f, "fmi2DoStep");
    f->fmi.terminate = (fmi2TerminateTYPE*)sym(f, "fmi2Terminate");
    f->fmi.freeInstance = (fmi2FreeInstanceTYPE*)sym(f, "fmi2FreeInstance");
}

static void fmi_instantiate(Fmu* f, int logging_on, double t0)
{
    char uri[PATH_MAX + 32];
    snprintf(uri, sizeof uri, "file://%s/resources", f->dir);
    f->instance = f->fmi.instantiate(f->name, fmi2CoSimulation, f->guid, uri, &callbacks, fmi2False,
                                     logging_on ? fmi2True : fmi2False);
    if (!f->instance) instantiate_failed("fmi2Instantiate", f);
    check(f->fmi.setupExperiment(f->instance, fmi2False, 0.0, t0, fmi2False, 0.0), "fmi2SetupExperiment", f);
}

static void fmi_enter_initialization(Fmu* f, double t0)
{
    (void)t0; /* given to fmi2SetupExperiment */
    check(f->fmi.enterInit(f->instance), "fmi2EnterInitializationMode", f);
}

static void fmi_exit_initialization(Fmu* f) { check(f->fmi.exitInit(f->instance), "fmi2ExitInitializationMode", f); }

static double fmi_get(Fmu* f, char type, unsigned int vr)
{
    if (type == 'i') {
        fmi2Integer v;
        check(f->fmi.getInteger(f->instance, &vr, 1, &v), "fmi2GetInteger", f);
        return v;
    }
    if (type == 'b') {
        fmi2Boolean v;
        check(f->fmi.getBoolean(f->instance, &vr, 1, &v), "fmi2GetBoolean", f);
        return v ? 1.0 : 0.0;
    }
    {
        fmi2Real v;
        check(f->fmi.getReal(f->instance, &vr, 1, &v), "fmi2GetReal", f);
        return v;
    }
}

static void fmi_set(Fmu* f, char type, unsigned int vr, double value)
{
    if (type == 'i') {
        fmi2Integer v = (fmi2Integer)value;
        check(f->fmi.setInteger(f->instance, &vr, 1, &v), "fmi2SetInteger", f);
    } else if (type == 'b') {
        fmi2Boolean v = value != 0.0 ? fmi2True : fmi2False;
        check(f->fmi.setBoolean(f->instance, &vr, 1, &v), "fmi2SetBoolean", f);
    } else {
        fmi2Real v = value;
        check(f->fmi.setReal(f->instance, &vr, 1, &v), "fmi2SetReal", f);
    }
}

static int fmi_do_step(Fmu* f, double t, double h)
{
    check(f->fmi.doStep(f->instance, t, h, fmi2True), "fmi2DoStep", f);
    return 0;
}

static void fmi_terminate(Fmu* f)
{
    check(f->fmi.terminate(f->instance), "fmi2Terminate", f);
    f->fmi.freeInstance(f->instance);
}
