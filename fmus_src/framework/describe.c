/*
 * Writes modelDescription.xml (FMI 2.0 or FMI 3.0) or the FMI 3.0
 * buildDescription.xml to stdout from the same variable table the FMU binary is
 * compiled from, so the two cannot disagree. Built and run on the build machine by
 * fmu_build/CMakeLists.txt; not part of the FMU.
 */
#include <stdio.h>
#include <string.h>

#include "model.h"

#define STR_(x) #x
#define STR(x) STR_(x)

#ifndef MODEL_SOURCE_FILES
#define MODEL_SOURCE_FILES ""
#endif

/* SI base-unit exponents of the units used, so importers can check and convert. */
typedef struct { const char *name; int kg, m, s, A, K, mol, cd, rad; double factor; } UnitDef;
static const UnitDef UNITS[] = {
    {"1", 0, 0, 0, 0, 0, 0, 0, 0, 1},      {"s", 0, 0, 1, 0, 0, 0, 0, 0, 1},
    {"m", 0, 1, 0, 0, 0, 0, 0, 0, 1},      {"kg", 1, 0, 0, 0, 0, 0, 0, 0, 1},
    {"V", 1, 2, -3, -1, 0, 0, 0, 0, 1},    {"A", 0, 0, 0, 1, 0, 0, 0, 0, 1},
    {"W", 1, 2, -3, 0, 0, 0, 0, 0, 1},     {"J", 1, 2, -2, 0, 0, 0, 0, 0, 1},
    {"N", 1, 1, -2, 0, 0, 0, 0, 0, 1},     {"N.m", 1, 2, -2, 0, 0, 0, 0, 0, 1},
    {"Ohm", 1, 2, -3, -2, 0, 0, 0, 0, 1},  {"H", 1, 2, -2, -2, 0, 0, 0, 0, 1},
    {"F", -1, -2, 4, 2, 0, 0, 0, 0, 1},    {"Wb", 1, 2, -2, -1, 0, 0, 0, 0, 1},
    {"rad/s", 0, 0, -1, 0, 0, 0, 0, 1, 1}, {"rad", 0, 0, 0, 0, 0, 0, 0, 1, 1},
    {"m/s", 0, 1, -1, 0, 0, 0, 0, 0, 1},   {"m/s2", 0, 1, -2, 0, 0, 0, 0, 0, 1},
    {"kg.m2", 1, 2, 0, 0, 0, 0, 0, 0, 1},  {"Hz", 0, 0, -1, 0, 0, 0, 0, 0, 1},
    {"N.s/m", 1, 0, -1, 0, 0, 0, 0, 0, 1}, {"N.s2/m2", 1, -1, 0, 0, 0, 0, 0, 0, 1},
    {"N.m.s/rad", 1, 2, -1, 0, 0, 0, 0, -1, 1}, {"N.m/A", 1, 2, -2, -1, 0, 0, 0, 0, 1},
    {"V.s/rad", 1, 2, -2, -1, 0, 0, 0, -1, 1},  {"permille", 0, 0, 0, 0, 0, 0, 0, 0, 0.001},
    {"1/s", 0, 0, -1, 0, 0, 0, 0, 0, 1},   {"A/s", 0, 0, -1, 1, 0, 0, 0, 0, 1},
    {"V/s", 1, 2, -4, -1, 0, 0, 0, 0, 1},  {"rad/s2", 0, 0, -2, 0, 0, 0, 0, 1, 1},
    {"m/s3", 0, 1, -3, 0, 0, 0, 0, 0, 1},  {"1/A", 0, 0, 0, -1, 0, 0, 0, 0, 1},
    {"N/s", 1, 1, -3, 0, 0, 0, 0, 0, 1},   {"N.m/s", 1, 2, -3, 0, 0, 0, 0, 0, 1},
    {"Wb/s", 1, 2, -3, -1, 0, 0, 0, 0, 1}, {"A/V", -1, -2, 3, 2, 0, 0, 0, 0, 1},
    {"N.m/(m/s2)", 1, 1, 0, 0, 0, 0, 0, 0, 1}, {"A/(m/s2)", 0, -1, 2, 1, 0, 0, 0, 0, 1},
    {"1/V", -1, -2, 3, 1, 0, 0, 0, 0, 1},  {"A/(V.s)", -1, -2, 2, 2, 0, 0, 0, 0, 1},
    {"N/(m/s)", 1, 0, -1, 0, 0, 0, 0, 0, 1}, {"N/m", 1, 0, -2, 0, 0, 0, 0, 0, 1},
    {"m2", 0, 2, 0, 0, 0, 0, 0, 0, 1},
    {"Ohm/s", 1, 2, -4, -2, 0, 0, 0, 0, 1},
    {"Ohm/km", 1, 1, -3, -2, 0, 0, 0, 0, 0.001},
};
#define NUNITS (sizeof UNITS / sizeof UNITS[0])

static void xml_escape(const char *s) {
    for (; *s; s++) {
        switch (*s) {
        case '&': fputs("&amp;", stdout); break;
        case '<': fputs("&lt;", stdout); break;
        case '>': fputs("&gt;", stdout); break;
        case '"': fputs("&quot;", stdout); break;
        default: putchar(*s);
        }
    }
}

static const char *causality_name(Causality c) {
    static const char *n[] = {"parameter", "calculatedParameter", "input", "output", "local"};
    return n[c];
}
static const char *variability_name(Variability v) {
    static const char *n[] = {"constant", "fixed", "tunable", "discrete", "continuous"};
    return n[v];
}
static const char *initial_name(Initial i) {
    static const char *n[] = {NULL, "exact", "approx", "calculated"};
    return n[i];
}

static int derivative_of(int k) { /* 1-based index of the state whose derivative variable k is, or 0 */
    for (int i = 0; i < NX; i++)
        if (MODEL_VARS[k].offset == DERIVATIVE_OFFSET[i])
            for (int j = 0; j < NUMBER_OF_VARIABLES; j++)
                if (MODEL_VARS[j].offset == STATE_OFFSET[i]) return j + 1;
    return 0;
}

static int is_state(int k) {
    for (int i = 0; i < NX; i++)
        if (MODEL_VARS[k].offset == STATE_OFFSET[i]) return 1;
    return 0;
}

/* The table of MODEL_OUTPUT_DEPENDENCIES: output, then the inputs it depends on. */
typedef struct {
    int output;
    int inputs[16];
    int n_inputs;
} OutputDeps;

#define D(name, ...) {VR_##name, {0, ##__VA_ARGS__}, (int)(sizeof((int[]){0, ##__VA_ARGS__}) / sizeof(int)) - 1},
static const OutputDeps OUTPUT_DEPS[] = {
    MODEL_OUTPUT_DEPENDENCIES(D)
    {-1, {0}, 0}};
#undef D

static const OutputDeps *declared_deps(int k) {
    for (size_t i = 0; OUTPUT_DEPS[i].output >= 0; i++)
        if (OUTPUT_DEPS[i].output == k) return &OUTPUT_DEPS[i];
    return NULL;
}

/* dependencies="..." of an output (FMI 2.0: 1-based indices, FMI 3.0: value
 * references): a state output depends on itself; a declared output on every state
 * and its listed inputs; nothing is printed for the others (they may depend on every
 * known). */
static void print_dependencies(int k, int base) {
    int i, j, first = 1;
    const OutputDeps *d = declared_deps(k);
    if (!is_state(k) && !d) return;
    printf(" dependencies=\"");
    for (j = 0; j < NUMBER_OF_VARIABLES; j++) {
        int dep = 0;
        if (is_state(k)) dep = j == k;
        else {
            dep = is_state(j);
            for (i = 1; i <= d->n_inputs; i++) dep |= d->inputs[i] == j;
        }
        if (dep) {
            printf(first ? "%d" : " %d", j + base);
            first = 0;
        }
    }
    printf("\"");
}

static int has_start(const VarInfo *v) {
    return v->causality == C_INPUT || v->causality == C_PARAMETER || v->initial == I_EXACT || v->initial == I_APPROX;
}

static const UnitDef *find_unit(const char *name) {
    for (size_t i = 0; i < NUNITS; i++)
        if (!strcmp(UNITS[i].name, name)) return &UNITS[i];
    return NULL;
}

static void source_files(void) {
    char buf[1024];
    char *tok;
    snprintf(buf, sizeof buf, "%s", MODEL_SOURCE_FILES);
    printf("    <SourceFiles>\n");
    for (tok = strtok(buf, ","); tok; tok = strtok(NULL, ",")) printf("      <File name=\"%s\"/>\n", tok);
    printf("    </SourceFiles>\n");
}

/* Units actually used, in order of first use (same XML in FMI 2.0 and 3.0). */
static int print_units(void) {
    const char *used[64];
    int nused = 0, i, k;
    for (k = 0; k < NUMBER_OF_VARIABLES; k++) {
        const char *u = MODEL_VARS[k].unit;
        int seen = 0;
        if (MODEL_VARS[k].type != T_REAL || !u || !*u) continue;
        for (i = 0; i < nused; i++) seen |= !strcmp(used[i], u);
        if (!seen && nused < 64) used[nused++] = u;
    }
    if (NZ > 0) { /* FMI 3.0 declares the event indicators as variables of unit "1" */
        int seen = 0;
        for (i = 0; i < nused; i++) seen |= !strcmp(used[i], "1");
        if (!seen && nused < 64) used[nused++] = "1";
    }
    printf("  <UnitDefinitions>\n");
    for (i = 0; i < nused; i++) {
        const UnitDef *d = find_unit(used[i]);
        if (!d) {
            fprintf(stderr, "describe: unit '%s' has no SI definition in describe.c\n", used[i]);
            return 1;
        }
        printf("    <Unit name=\"%s\"><BaseUnit", used[i]);
        if (d->kg) printf(" kg=\"%d\"", d->kg);
        if (d->m) printf(" m=\"%d\"", d->m);
        if (d->s) printf(" s=\"%d\"", d->s);
        if (d->A) printf(" A=\"%d\"", d->A);
        if (d->rad) printf(" rad=\"%d\"", d->rad);
        if (d->factor != 1) printf(" factor=\"%g\"", d->factor);
        printf("/></Unit>\n");
    }
    printf("  </UnitDefinitions>\n");
    return 0;
}

static void print_log_categories_and_experiment(void) {
    printf("  <LogCategories>\n"
           "    <Category name=\"logEvents\" description=\"Events (mode switches) inside the model\"/>\n"
           "    <Category name=\"logStatusWarning\" description=\"Warnings\"/>\n"
           "    <Category name=\"logStatusError\" description=\"Errors: rejected calls and values\"/>\n"
           "  </LogCategories>\n");
    printf("  <DefaultExperiment startTime=\"0\" stopTime=\"%g\" stepSize=\"%g\"/>\n", MODEL_DEFAULT_STOP_TIME,
           MODEL_DEFAULT_STEP_SIZE);
}

static void print_description_attribute(void) {
    printf("  description=\"");
    xml_escape(MODEL_DESCRIPTION);
    printf("\"\n  author=\"traction-cosim\" version=\"" MODEL_VERSION "\" generationTool=\"traction-cosim fmus_src/framework\"\n");
}

/* FMI 2.0 section 2.2.8 / FMI 3.0 section 2.4.8: outputs with initial approx or
 * calculated, calculated parameters, and states and derivatives with initial approx
 * or calculated. */
static int is_initial_unknown(int k) {
    const VarInfo *v = &MODEL_VARS[k];
    int calc = v->initial == I_APPROX || v->initial == I_CALCULATED;
    return (v->causality == C_OUTPUT && calc) || v->causality == C_CALCULATED_PARAMETER ||
           ((is_state(k) || derivative_of(k)) && calc);
}

/* name, valueReference, description, causality, variability and initial of variable
 * k: the same attributes in FMI 2.0 (on ScalarVariable) and FMI 3.0. */
static void print_variable_attributes(int k) {
    const VarInfo *v = &MODEL_VARS[k];
    printf(" name=\"%s\" valueReference=\"%d\" description=\"", v->name, k);
    xml_escape(v->description);
    printf("\" causality=\"%s\" variability=\"%s\"", causality_name(v->causality), variability_name(v->variability));
    if (v->initial != I_NONE && v->causality != C_INPUT) printf(" initial=\"%s\"", initial_name(v->initial));
}

/* unit, min, max, start and derivative of variable k (FMI 2.0: on the type element,
 * FMI 3.0: on the variable); derivative_ref < 0 when k is no derivative. */
static void print_value_attributes(int k, int derivative_ref) {
    const VarInfo *v = &MODEL_VARS[k];
    switch (v->type) {
    case T_REAL:
        if (v->unit && *v->unit) printf(" unit=\"%s\"", v->unit);
        if (isfinite(v->min)) printf(" min=\"%.17g\"", v->min);
        if (isfinite(v->max)) printf(" max=\"%.17g\"", v->max);
        if (has_start(v)) printf(" start=\"%.17g\"", v->start);
        if (derivative_ref >= 0) printf(" derivative=\"%d\"", derivative_ref);
        break;
    case T_INTEGER:
        if (isfinite(v->min)) printf(" min=\"%d\"", (int)v->min);
        if (isfinite(v->max)) printf(" max=\"%d\"", (int)v->max);
        if (has_start(v)) printf(" start=\"%d\"", (int)v->start);
        break;
    case T_BOOLEAN:
        if (has_start(v)) printf(" start=\"%s\"", v->start != 0 ? "true" : "false");
        break;
    }
}

static int describe_fmi2(void) {
    int i, k;
    printf("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    printf("<fmiModelDescription fmiVersion=\"2.0\" modelName=\"%s\" guid=\"%s\"\n", STR(MODEL_IDENTIFIER), MODEL_GUID);
    print_description_attribute();
    printf("  variableNamingConvention=\"flat\" numberOfEventIndicators=\"%d\">\n", NZ);

    printf("  <ModelExchange modelIdentifier=\"%s\" canGetAndSetFMUstate=\"true\" canSerializeFMUstate=\"true\""
           " providesDirectionalDerivative=\"false\" canNotUseMemoryManagementFunctions=\"false\""
           " canBeInstantiatedOnlyOncePerProcess=\"false\" needsExecutionTool=\"false\""
           " completedIntegratorStepNotNeeded=\"false\">\n", STR(MODEL_IDENTIFIER));
    source_files();
    printf("  </ModelExchange>\n");
    printf("  <CoSimulation modelIdentifier=\"%s\" canGetAndSetFMUstate=\"true\" canSerializeFMUstate=\"true\""
           " canHandleVariableCommunicationStepSize=\"true\" canInterpolateInputs=\"true\""
           " maxOutputDerivativeOrder=\"1\" canRunAsynchronuously=\"false\" providesDirectionalDerivative=\"false\""
           " canNotUseMemoryManagementFunctions=\"false\" canBeInstantiatedOnlyOncePerProcess=\"false\""
           " needsExecutionTool=\"false\">\n", STR(MODEL_IDENTIFIER));
    source_files();
    printf("  </CoSimulation>\n");
    if (print_units()) return 1;
    print_log_categories_and_experiment();

    printf("  <ModelVariables>\n");
    for (k = 0; k < NUMBER_OF_VARIABLES; k++) {
        static const char *type_element[] = {"Real", "Integer", "Boolean"};
        const int der = derivative_of(k);
        printf("    <!-- %d --><ScalarVariable", k + 1);
        print_variable_attributes(k);
        printf(">\n      <%s", type_element[MODEL_VARS[k].type]);
        print_value_attributes(k, der ? der : -1); /* derivative="...": 1-based index of the state */
        printf("/>\n    </ScalarVariable>\n");
    }
    printf("  </ModelVariables>\n");

    printf("  <ModelStructure>\n    <Outputs>\n");
    for (k = 0; k < NUMBER_OF_VARIABLES; k++)
        if (MODEL_VARS[k].causality == C_OUTPUT) {
            printf("      <Unknown index=\"%d\"", k + 1);
            print_dependencies(k, 1);
            printf("/>\n");
        }
    printf("    </Outputs>\n");
    if (NX > 0) { /* the schema wants at least one Unknown in a Derivatives element */
        printf("    <Derivatives>\n");
        for (i = 0; i < NX; i++)
            for (k = 0; k < NUMBER_OF_VARIABLES; k++)
                if (MODEL_VARS[k].offset == DERIVATIVE_OFFSET[i]) printf("      <Unknown index=\"%d\"/>\n", k + 1);
        printf("    </Derivatives>\n");
    }
    printf("    <InitialUnknowns>\n");
    for (k = 0; k < NUMBER_OF_VARIABLES; k++)
        if (is_initial_unknown(k)) printf("      <Unknown index=\"%d\"/>\n", k + 1);
    printf("    </InitialUnknowns>\n  </ModelStructure>\n");
    printf("</fmiModelDescription>\n");
    return 0;
}

/* FMI 3.0: value references of the model's variables as in FMI 2.0; `time` and the
 * event indicators (FMI 3.0 declares them as variables) come after them (fmi3.c). */
static int describe_fmi3(void) {
    int i, k;
    printf("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    printf("<fmiModelDescription fmiVersion=\"3.0\" modelName=\"%s\" instantiationToken=\"%s\"\n",
           STR(MODEL_IDENTIFIER), MODEL_GUID);
    print_description_attribute();
    printf("  variableNamingConvention=\"flat\">\n");
    printf("  <ModelExchange modelIdentifier=\"%s\" canGetAndSetFMUState=\"true\" canSerializeFMUState=\"true\""
           " needsCompletedIntegratorStep=\"true\" providesDirectionalDerivatives=\"false\""
           " providesAdjointDerivatives=\"false\" canBeInstantiatedOnlyOncePerProcess=\"false\""
           " needsExecutionTool=\"false\"/>\n", STR(MODEL_IDENTIFIER));
    printf("  <CoSimulation modelIdentifier=\"%s\" canGetAndSetFMUState=\"true\" canSerializeFMUState=\"true\""
           " canHandleVariableCommunicationStepSize=\"true\" hasEventMode=\"false\" providesIntermediateUpdate=\"false\""
           " canReturnEarlyAfterIntermediateUpdate=\"false\" maxOutputDerivativeOrder=\"1\""
           " providesDirectionalDerivatives=\"false\" providesAdjointDerivatives=\"false\""
           " canBeInstantiatedOnlyOncePerProcess=\"false\" needsExecutionTool=\"false\"/>\n", STR(MODEL_IDENTIFIER));
    if (print_units()) return 1;
    print_log_categories_and_experiment();

    printf("  <ModelVariables>\n");
    for (k = 0; k < NUMBER_OF_VARIABLES; k++) {
        static const char *type_element[] = {"Float64", "Int32", "Boolean"};
        const int der = derivative_of(k);
        printf("    <%s", type_element[MODEL_VARS[k].type]);
        print_variable_attributes(k);
        print_value_attributes(k, der ? der - 1 : -1); /* derivative="...": value reference of the state */
        printf("/>\n");
    }
    printf("    <Float64 name=\"time\" valueReference=\"%d\" causality=\"independent\" variability=\"continuous\""
           " description=\"Simulation time\" unit=\"s\"/>\n", NUMBER_OF_VARIABLES);
    for (i = 0; i < NZ; i++)
        printf("    <Float64 name=\"event_indicator_%d\" valueReference=\"%d\" causality=\"local\""
               " variability=\"continuous\" initial=\"calculated\" unit=\"1\""
               " description=\"Event indicator %d of the model (a zero crossing triggers an event)\"/>\n",
               i, NUMBER_OF_VARIABLES + 1 + i, i);
    printf("  </ModelVariables>\n");

    printf("  <ModelStructure>\n");
    for (k = 0; k < NUMBER_OF_VARIABLES; k++)
        if (MODEL_VARS[k].causality == C_OUTPUT) {
            printf("    <Output valueReference=\"%d\"", k);
            print_dependencies(k, 0);
            printf("/>\n");
        }
    for (i = 0; i < NX; i++)
        for (k = 0; k < NUMBER_OF_VARIABLES; k++)
            if (MODEL_VARS[k].offset == DERIVATIVE_OFFSET[i]) printf("    <ContinuousStateDerivative valueReference=\"%d\"/>\n", k);
    for (k = 0; k < NUMBER_OF_VARIABLES; k++)
        if (is_initial_unknown(k)) printf("    <InitialUnknown valueReference=\"%d\"/>\n", k);
    for (i = 0; i < NZ; i++) printf("    <EventIndicator valueReference=\"%d\"/>\n", NUMBER_OF_VARIABLES + 1 + i);
    printf("  </ModelStructure>\n");
    printf("</fmiModelDescription>\n");
    return 0;
}

/* FMI 3.0 sources/buildDescription.xml: how an importer rebuilds the binary. */
static int describe_build(void) {
    char buf[1024];
    char *tok;
    snprintf(buf, sizeof buf, "%s", MODEL_SOURCE_FILES);
    printf("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    printf("<fmiBuildDescription fmiVersion=\"3.0\">\n");
    printf("  <BuildConfiguration modelIdentifier=\"%s\" description=\"Plain C99 (gnu99) with libm; "
           "the FMI 3.0 headers come from the importer\">\n", STR(MODEL_IDENTIFIER));
    printf("    <SourceFileSet language=\"C99\">\n");
    for (tok = strtok(buf, ","); tok; tok = strtok(NULL, ",")) printf("      <SourceFile name=\"%s\"/>\n", tok);
    printf("    </SourceFileSet>\n");
    printf("    <Library name=\"m\"/>\n");
    printf("  </BuildConfiguration>\n</fmiBuildDescription>\n");
    return 0;
}

/* A state has initial="calculated" exactly when MODEL_STATE_STARTS gives its start
 * (model.h); otherwise it would silently start at 0, or its start be calculated while
 * the description lets a master set it. */
static int check_state_starts(void) {
    int k, bad = 0;
    for (k = 0; k < NUMBER_OF_VARIABLES; k++) {
        int listed = 0;
#define P(state, start) listed |= k == VR_##state;
        MODEL_STATE_STARTS(P)
#undef P
        if (!is_state(k) && listed) {
            fprintf(stderr, "describe: MODEL_STATE_STARTS lists '%s', which is not a state\n", MODEL_VARS[k].name);
            bad = 1;
        } else if (is_state(k) && listed != (MODEL_VARS[k].initial == I_CALCULATED)) {
            fprintf(stderr, "describe: state '%s' %s in MODEL_STATE_STARTS but has initial %s\n", MODEL_VARS[k].name,
                    listed ? "is" : "is not", listed ? "not calculated" : "calculated");
            bad = 1;
        }
    }
    return bad;
}

/* describe [2|3|build]: modelDescription.xml for FMI 2.0 (default) or 3.0, or the
 * FMI 3.0 buildDescription.xml. */
int main(int argc, char **argv) {
    const char *what = argc > 1 ? argv[1] : "2";
    if (check_state_starts()) return 1;
    if (!strcmp(what, "2")) return describe_fmi2();
    if (!strcmp(what, "3")) return describe_fmi3();
    if (!strcmp(what, "build")) return describe_build();
    fprintf(stderr, "usage: %s [2|3|build]\n", argv[0]);
    return 2;
}
