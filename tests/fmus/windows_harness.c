/*
 * The Windows half of tests/fmus/test_windows_binaries.py: loads one FMU's Windows DLL
 * with LoadLibrary, instantiates it for Co-Simulation, sets start values and inputs
 * during initialization, takes one communication step and prints outputs with
 * %.17g. Cross-compiled with mingw-w64 at test time and run under wine; the FMI
 * types come from fmpy's c-code folder.
 *
 *   windows_harness <2|3> <dll> <guid/token> <step> [r|i|b:<vr>=<bits> ...] -- <vr> ...
 *
 * A start value is its type (r Real/Float64, i Integer/Int32, b Boolean), value
 * reference and the IEEE-754 bits of the value as a double in hex, so it arrives
 * exactly as Python had it. Prints "<vr> <value>" per requested Real/Float64 output,
 * or "error: ..." on stderr and exit status 1.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <windows.h>

#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"

#define MAX_VALUES 1024 /* TractionNetwork has about 600 outputs (64 trains, 32 substations) */

typedef struct {
    char type; /* 'r' Real/Float64, 'i' Integer/Int32, 'b' Boolean */
    unsigned vr;
    double value;
} StartValue;

static StartValue starts[MAX_VALUES];
static unsigned outputs[MAX_VALUES];
static int n_starts, n_outputs;

/* "<type>:<vr>=<hex bits>" */
static int parse_start(const char *arg, StartValue *s) {
    char *end;
    unsigned long long bits;
    if (!arg[0] || !strchr("rib", arg[0]) || arg[1] != ':') return 0;
    s->type = arg[0];
    s->vr = (unsigned)strtoul(arg + 2, &end, 10);
    if (*end != '=') return 0;
    bits = strtoull(end + 1, &end, 16);
    if (*end) return 0;
    memcpy(&s->value, &bits, sizeof s->value);
    return 1;
}

static int fail(const char *fmt, ...) {
    va_list ap;
    fputs("error: ", stderr);
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fputc('\n', stderr);
    return 1;
}

static void *symbol(HMODULE dll, const char *name) {
    void *p = (void *)GetProcAddress(dll, name);
    if (!p) fprintf(stderr, "error: %s is not exported\n", name);
    return p;
}

/* ---- FMI 2.0 ------------------------------------------------------------------------ */

static void log_fmi2(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                 fmi2String message, ...) {
    va_list ap;
    fprintf(stderr, "[%s] %s: ", name, category);
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fputc('\n', stderr);
}

#define LOAD2(name) fmi2##name##TYPE *name = (fmi2##name##TYPE *)symbol(dll, "fmi2" #name)

static int run_fmi2(HMODULE dll, const char *guid, double step) {
    LOAD2(Instantiate); LOAD2(SetupExperiment); LOAD2(EnterInitializationMode); LOAD2(ExitInitializationMode);
    LOAD2(SetReal); LOAD2(SetInteger); LOAD2(SetBoolean); LOAD2(DoStep); LOAD2(GetReal); LOAD2(Terminate);
    LOAD2(FreeInstance);
    fmi2CallbackFunctions callbacks = {log_fmi2, calloc, free, NULL, NULL};
    fmi2Component c;
    if (!Instantiate || !SetupExperiment || !EnterInitializationMode || !ExitInitializationMode || !SetReal ||
        !SetInteger || !SetBoolean || !DoStep || !GetReal || !Terminate || !FreeInstance)
        return 1;
    c = Instantiate("harness", fmi2CoSimulation, guid, NULL, &callbacks, fmi2False, fmi2False);
    if (!c) return fail("fmi2Instantiate returned NULL");
    if (SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK) return fail("fmi2SetupExperiment");
    if (EnterInitializationMode(c) != fmi2OK) return fail("fmi2EnterInitializationMode");
    for (int i = 0; i < n_starts; i++) {
        const fmi2ValueReference vr = starts[i].vr;
        fmi2Status status;
        if (starts[i].type == 'r') {
            const fmi2Real x = starts[i].value;
            status = SetReal(c, &vr, 1, &x);
        } else if (starts[i].type == 'i') {
            const fmi2Integer x = (fmi2Integer)starts[i].value;
            status = SetInteger(c, &vr, 1, &x);
        } else {
            const fmi2Boolean x = starts[i].value != 0.0;
            status = SetBoolean(c, &vr, 1, &x);
        }
        if (status != fmi2OK) return fail("setting value reference %u", vr);
    }
    if (ExitInitializationMode(c) != fmi2OK) return fail("fmi2ExitInitializationMode");
    if (DoStep(c, 0.0, step, fmi2True) != fmi2OK) return fail("fmi2DoStep");
    for (int i = 0; i < n_outputs; i++) {
        const fmi2ValueReference vr = outputs[i];
        fmi2Real x;
        if (GetReal(c, &vr, 1, &x) != fmi2OK) return fail("fmi2GetReal of value reference %u", vr);
        printf("%u %.17g\n", vr, x);
    }
    Terminate(c);
    FreeInstance(c);
    return 0;
}

/* ---- FMI 3.0 ------------------------------------------------------------------------ */

static void log_fmi3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    fprintf(stderr, "%s: %s\n", category, message);
}

#define LOAD3(name) fmi3##name##TYPE *name = (fmi3##name##TYPE *)symbol(dll, "fmi3" #name)

static int run_fmi3(HMODULE dll, const char *token, double step) {
    LOAD3(InstantiateCoSimulation); LOAD3(EnterInitializationMode); LOAD3(ExitInitializationMode);
    LOAD3(SetFloat64); LOAD3(SetInt32); LOAD3(SetBoolean); LOAD3(DoStep); LOAD3(GetFloat64); LOAD3(Terminate);
    LOAD3(FreeInstance);
    fmi3Instance c;
    fmi3Boolean event_handling_needed, terminate, early_return;
    fmi3Float64 last_time;
    if (!InstantiateCoSimulation || !EnterInitializationMode || !ExitInitializationMode || !SetFloat64 ||
        !SetInt32 || !SetBoolean || !DoStep || !GetFloat64 || !Terminate || !FreeInstance)
        return 1;
    c = InstantiateCoSimulation("harness", token, NULL, fmi3False, fmi3False, fmi3False, fmi3False, NULL, 0, NULL,
                                log_fmi3, NULL);
    if (!c) return fail("fmi3InstantiateCoSimulation returned NULL");
    if (EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) != fmi3OK)
        return fail("fmi3EnterInitializationMode");
    for (int i = 0; i < n_starts; i++) {
        const fmi3ValueReference vr = starts[i].vr;
        fmi3Status status;
        if (starts[i].type == 'r') {
            const fmi3Float64 x = starts[i].value;
            status = SetFloat64(c, &vr, 1, &x, 1);
        } else if (starts[i].type == 'i') {
            const fmi3Int32 x = (fmi3Int32)starts[i].value;
            status = SetInt32(c, &vr, 1, &x, 1);
        } else {
            const fmi3Boolean x = starts[i].value != 0.0;
            status = SetBoolean(c, &vr, 1, &x, 1);
        }
        if (status != fmi3OK) return fail("setting value reference %u", vr);
    }
    if (ExitInitializationMode(c) != fmi3OK) return fail("fmi3ExitInitializationMode");
    if (DoStep(c, 0.0, step, fmi3True, &event_handling_needed, &terminate, &early_return, &last_time) != fmi3OK)
        return fail("fmi3DoStep");
    for (int i = 0; i < n_outputs; i++) {
        const fmi3ValueReference vr = outputs[i];
        fmi3Float64 x;
        if (GetFloat64(c, &vr, 1, &x, 1) != fmi3OK) return fail("fmi3GetFloat64 of value reference %u", vr);
        printf("%u %.17g\n", vr, x);
    }
    Terminate(c);
    FreeInstance(c);
    return 0;
}

int main(int argc, char **argv) {
    HMODULE dll;
    int i = 5, fmi_version, status;
    if (argc < 6) return fail("usage: %s <2|3> <dll> <guid> <step> [r|i|b:<vr>=<bits> ...] -- <vr> ...", argv[0]);
    fmi_version = atoi(argv[1]);
    for (; i < argc && strcmp(argv[i], "--") != 0; i++) {
        if (n_starts == MAX_VALUES || !parse_start(argv[i], &starts[n_starts]))
            return fail("bad start value '%s'", argv[i]);
        n_starts++;
    }
    for (i++; i < argc; i++) {
        if (n_outputs == MAX_VALUES) return fail("too many outputs");
        outputs[n_outputs++] = (unsigned)strtoul(argv[i], NULL, 10);
    }
    dll = LoadLibraryA(argv[2]);
    if (!dll) return fail("LoadLibrary(%s) failed with error %lu", argv[2], (unsigned long)GetLastError());
    if (fmi_version == 2) status = run_fmi2(dll, argv[3], atof(argv[4]));
    else if (fmi_version == 3) status = run_fmi3(dll, argv[3], atof(argv[4]));
    else status = fail("FMI version must be 2 or 3, not %s", argv[1]);
    FreeLibrary(dll);
    return status;
}
