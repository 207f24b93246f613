/* A minimal FMI 2.0 / FMI 3.0 co-simulation host in plain C (no Python, no libm).
 *
 * The tests cross-compile it with the same Zig toolchain as the FMU and run it natively, under
 * Wine (x86_64-windows) and under qemu-user (aarch64-linux); the outputs must agree.
 *
 *   fmi_host VERSION LIBRARY TOKEN STEPS STEP_SIZE ARG...
 *
 * ARG: r<vr>=<value> Real/Float64 parameter, i<vr>=<value> Integer/Int32 parameter,
 *      e<vr>=<value> enumeration parameter (FMI 2.0 Integer, FMI 3.0 Int64),
 *      b<vr>=<0|1> Boolean parameter, s<vr> steering input, v<vr> speed input, o<vr> output.
 * Before step k the host sets steering = 0.2 (k mod 40 - 20) / 20 and speed = 2 + 0.1 (k mod 50)
 * (exact IEEE arithmetic, reproduced by the tests). After each step it prints
 *   k <hex bits of each output>
 * and, at the end, "ok". Any FMI call that does not return OK ends it with exit status 1.
 */
#include <inttypes.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h"
#if defined(__clang__)
#pragma clang diagnostic push
#pragma clang diagnostic ignored "-Wstrict-prototypes"
#endif
#include "fmi3FunctionTypes.h"
#if defined(__clang__)
#pragma clang diagnostic pop
#endif

#if defined(_WIN32)
#include <windows.h>
typedef HMODULE Library;
static Library open_library(const char *path) { return LoadLibraryA(path); }
static void *symbol(Library library, const char *name) {
    return (void *)(uintptr_t)GetProcAddress(library, name);
}
static const char *load_error(void) { return "LoadLibrary failed"; }
#else
#include <dlfcn.h>
typedef void *Library;
static Library open_library(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *symbol(Library library, const char *name) { return dlsym(library, name); }
static const char *load_error(void) { return dlerror(); }
#endif

#define MAX_ITEMS 64

typedef struct {
    char kind;
    unsigned int vr;
    double real;
    long long integer;
} Item;

static Library library;

static void *require(const char *name) {
    void *function = symbol(library, name);
    if (!function) {
        fprintf(stderr, "missing symbol %s\n", name);
        exit(1);
    }
    return function;
}

#define CHECK(call)                                                                               \
    do {                                                                                          \
        int status_ = (int)(call);                                                                \
        if (status_ != 0) {                                                                       \
            fprintf(stderr, "%s returned %d\n", #call, status_);                                  \
            exit(1);                                                                              \
        }                                                                                         \
    } while (0)

static void print_bits(double value) {
    uint64_t bits;
    memcpy(&bits, &value, sizeof(bits));
    printf(" %016" PRIx64, bits);
}

static double steering_at(int k) { return 0.2 * (double)(k % 40 - 20) / 20.0; }
static double speed_at(int k) { return 2.0 + 0.1 * (double)(k % 50); }

static void fmi2_logger(fmi2ComponentEnvironment environment, fmi2String name, fmi2Status status,
                        fmi2String category, fmi2String message, ...) {
    (void)environment;
    va_list args;
    va_start(args, message);
    fprintf(stderr, "[%s %d %s] ", name ? name : "", (int)status, category ? category : "");
    vfprintf(stderr, message, args);
    fputc('\n', stderr);
    va_end(args);
}

static void fmi3_logger(fmi3InstanceEnvironment environment, fmi3Status status,
                        fmi3String category, fmi3String message) {
    (void)environment;
    fprintf(stderr, "[%d %s] %s\n", (int)status, category ? category : "", message);
}

static void run_fmi2(const char *token, int steps, double h, const Item *items, int n) {
    fmi2CallbackFunctions callbacks = {fmi2_logger, calloc, free, NULL, NULL};
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)require("fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)require("fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter =
        (fmi2EnterInitializationModeTYPE *)require("fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *exit_init =
        (fmi2ExitInitializationModeTYPE *)require("fmi2ExitInitializationMode");
    fmi2SetRealTYPE *set_real = (fmi2SetRealTYPE *)require("fmi2SetReal");
    fmi2GetRealTYPE *get_real = (fmi2GetRealTYPE *)require("fmi2GetReal");
    fmi2SetIntegerTYPE *set_integer = (fmi2SetIntegerTYPE *)require("fmi2SetInteger");
    fmi2SetBooleanTYPE *set_boolean = (fmi2SetBooleanTYPE *)require("fmi2SetBoolean");
    fmi2DoStepTYPE *do_step = (fmi2DoStepTYPE *)require("fmi2DoStep");
    fmi2TerminateTYPE *terminate = (fmi2TerminateTYPE *)require("fmi2Terminate");
    fmi2FreeInstanceTYPE *free_instance = (fmi2FreeInstanceTYPE *)require("fmi2FreeInstance");

    fmi2Component c = instantiate("host", fmi2CoSimulation, token, NULL, &callbacks, fmi2False,
                                  fmi2False);
    if (!c) {
        fprintf(stderr, "fmi2Instantiate failed\n");
        exit(1);
    }
    CHECK(setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK(enter(c));
    for (int i = 0; i < n; i++) {
        const fmi2ValueReference vr = items[i].vr;
        if (items[i].kind == 'r') CHECK(set_real(c, &vr, 1, &items[i].real));
        if (items[i].kind == 'i' || items[i].kind == 'e') {
            const fmi2Integer value = (fmi2Integer)items[i].integer;
            CHECK(set_integer(c, &vr, 1, &value));
        }
        if (items[i].kind == 'b') {
            const fmi2Boolean value = items[i].integer ? fmi2True : fmi2False;
            CHECK(set_boolean(c, &vr, 1, &value));
        }
    }
    CHECK(exit_init(c));
    double time = 0.0;
    for (int k = 0; k < steps; k++) {
        for (int i = 0; i < n; i++) {
            const fmi2ValueReference vr = items[i].vr;
            double value = items[i].kind == 's' ? steering_at(k) : speed_at(k);
            if (items[i].kind == 's' || items[i].kind == 'v') CHECK(set_real(c, &vr, 1, &value));
        }
        CHECK(do_step(c, time, h, fmi2True));
        time += h;
        printf("%d", k);
        for (int i = 0; i < n; i++) {
            if (items[i].kind != 'o') continue;
            const fmi2ValueReference vr = items[i].vr;
            double value;
            CHECK(get_real(c, &vr, 1, &value));
            print_bits(value);
        }
        printf("\n");
    }
    CHECK(terminate(c));
    free_instance(c);
}

static void run_fmi3(const char *token, int steps, double h, const Item *items, int n) {
    fmi3InstantiateCoSimulationTYPE *instantiate =
        (fmi3InstantiateCoSimulationTYPE *)require("fmi3InstantiateCoSimulation");
    fmi3EnterInitializationModeTYPE *enter =
        (fmi3EnterInitializationModeTYPE *)require("fmi3EnterInitializationMode");
    fmi3ExitInitializationModeTYPE *exit_init =
        (fmi3ExitInitializationModeTYPE *)require("fmi3ExitInitializationMode");
    fmi3SetFloat64TYPE *set_float = (fmi3SetFloat64TYPE *)require("fmi3SetFloat64");
    fmi3GetFloat64TYPE *get_float = (fmi3GetFloat64TYPE *)require("fmi3GetFloat64");
    fmi3SetInt32TYPE *set_int32 = (fmi3SetInt32TYPE *)require("fmi3SetInt32");
    fmi3SetInt64TYPE *set_int64 = (fmi3SetInt64TYPE *)require("fmi3SetInt64");
    fmi3SetBooleanTYPE *set_boolean = (fmi3SetBooleanTYPE *)require("fmi3SetBoolean");
    fmi3DoStepTYPE *do_step = (fmi3DoStepTYPE *)require("fmi3DoStep");
    fmi3TerminateTYPE *terminate = (fmi3TerminateTYPE *)require("fmi3Terminate");
    fmi3FreeInstanceTYPE *free_instance = (fmi3FreeInstanceTYPE *)require("fmi3FreeInstance");

    fmi3Instance c = instantiate("host", token, NULL, fmi3False, fmi3False, fmi3False, fmi3False,
                                 NULL, 0, NULL, fmi3_logger, NULL);
    if (!c) {
        fprintf(stderr, "fmi3InstantiateCoSimulation failed\n");
        exit(1);
    }
    CHECK(enter(c, fmi3False, 0.0, 0.0, fmi3False, 0.0));
    for (int i = 0; i < n; i++) {
        const fmi3ValueReference vr = items[i].vr;
        if (items[i].kind == 'r') CHECK(set_float(c, &vr, 1, &items[i].real, 1));
        if (items[i].kind == 'i') {
            const fmi3Int32 value = (fmi3Int32)items[i].integer;
            CHECK(set_int32(c, &vr, 1, &value, 1));
        }
        if (items[i].kind == 'e') {
            const fmi3Int64 value = (fmi3Int64)items[i].integer;
            CHECK(set_int64(c, &vr, 1, &value, 1));
        }
        if (items[i].kind == 'b') {
            const fmi3Boolean value = items[i].integer ? fmi3True : fmi3False;
            CHECK(set_boolean(c, &vr, 1, &value, 1));
        }
    }
    CHECK(exit_init(c));
    double time = 0.0;
    for (int k = 0; k < steps; k++) {
        for (int i = 0; i < n; i++) {
            const fmi3ValueReference vr = items[i].vr;
            double value = items[i].kind == 's' ? steering_at(k) : speed_at(k);
            if (items[i].kind == 's' || items[i].kind == 'v')
                CHECK(set_float(c, &vr, 1, &value, 1));
        }
        fmi3Boolean event = fmi3False, terminate_now = fmi3False, early = fmi3False;
        fmi3Float64 last = 0.0;
        CHECK(do_step(c, time, h, fmi3True, &event, &terminate_now, &early, &last));
        time += h;
        printf("%d", k);
        for (int i = 0; i < n; i++) {
            if (items[i].kind != 'o') continue;
            const fmi3ValueReference vr = items[i].vr;
            double value;
            CHECK(get_float(c, &vr, 1, &value, 1));
            print_bits(value);
        }
        printf("\n");
    }
    CHECK(terminate(c));
    free_instance(c);
}

int main(int argc, char **argv) {
    if (argc < 6 || argc - 6 > MAX_ITEMS) {
        fprintf(stderr, "usage: fmi_host VERSION LIBRARY TOKEN STEPS STEP_SIZE ARG...\n");
        return 2;
    }
    const int version = atoi(argv[1]);
    const int steps = atoi(argv[4]);
    const double h = strtod(argv[5], NULL);
    Item items[MAX_ITEMS];
    int n = 0;
    for (int a = 6; a < argc; a++, n++) {
        const char *arg = argv[a];
        char *end;
        items[n].kind = arg[0];
        items[n].vr = (unsigned int)strtoul(arg + 1, &end, 10);
        items[n].real = 0.0;
        items[n].integer = 0;
        if (*end == '=') {
            items[n].real = strtod(end + 1, NULL);
            items[n].integer = strtoll(end + 1, NULL, 10);
        }
        if (!strchr("riebsvo", items[n].kind)) {
            fprintf(stderr, "bad argument %s\n", arg);
            return 2;
        }
    }
    library = open_library(argv[2]);
    if (!library) {
        fprintf(stderr, "cannot load %s: %s\n", argv[2], load_error());
        return 1;
    }
    if (version == 2) {
        run_fmi2(argv[3], steps, h, items, n);
    } else if (version == 3) {
        run_fmi3(argv[3], steps, h, items, n);
    } else {
        fprintf(stderr, "VERSION must be 2 or 3\n");
        return 2;
    }
    printf("ok\n");
    fflush(stdout);
    return 0;
}
