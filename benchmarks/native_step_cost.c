/*
 * native_step_cost.c - what GallopingLineNative's fmi2DoStep costs above the physics.
 *
 * Built and run by benchmarks/native_fmu.py. It times, in one process, on the same
 * start state and inputs:
 *   1. gl_step (the compiled kernel's communication step, linked here from the objects
 *      galloping_native.aot emits) on a model assembled by gl_assemble from the raw
 *      parameters given on the command line;
 *   2. fmi2DoStep of the FMU's shared library (dlopen), which calls the same gl_step.
 * and prints both per call and their difference, the FMI layer's cost per step.
 *
 *   native_step_cost LIBRARY GUID STEPS DT R0 R1 ... (kernel.raw_size(2) values)
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"
#include "galloping_kernel.h"

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

static void logger(fmi2ComponentEnvironment e, fmi2String name, fmi2Status s, fmi2String c,
                   fmi2String message, ...) {
    (void)e; (void)s; (void)c;
    fprintf(stderr, "%s: %s\n", name, message);
}

#define N 2
#define NQ 16

int main(int argc, char **argv) {
    long steps, i, k;
    double dt, R[64], s[6 * N] = {0.01, 0.01, 0.01, 0.01}, u[GL_N_INPUTS] = {5.0};
    double *M, *work, *jac, *awork, out[3 * N + GL_N_EXTRA_OUTPUTS], t0, t_kernel, t_fmi, best_k = 1e9, best_f = 1e9;
    void *lib;
    fmi2Component c;
    fmi2CallbackFunctions cb = {logger, NULL, NULL, NULL, NULL};
    int64_t nr = gl_raw_size(N);
    if (argc != 5 + nr) { fprintf(stderr, "usage: %s LIBRARY GUID STEPS DT R[%ld]\n", argv[0], (long)nr); return 1; }
    steps = atol(argv[3]);
    dt = atof(argv[4]);
    for (i = 0; i < nr; i++) R[i] = atof(argv[5 + i]);
    M = calloc((size_t)gl_packed_size(N, NQ), sizeof(double));
    work = calloc((size_t)gl_step_work_size(N), sizeof(double));
    jac = calloc(4 * 36 * N * N, sizeof(double));
    awork = calloc((size_t)gl_assemble_work_size(N), sizeof(double));
    M[GL_M_N] = N;
    M[GL_M_NQ] = NQ;
    gl_assemble(R, M, jac, awork);

    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 3; }
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)dlsym(lib, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)dlsym(lib, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter = (fmi2EnterInitializationModeTYPE *)dlsym(lib, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *exit_ = (fmi2ExitInitializationModeTYPE *)dlsym(lib, "fmi2ExitInitializationMode");
    fmi2FreeFMUstateTYPE *free_state = (fmi2FreeFMUstateTYPE *)dlsym(lib, "fmi2FreeFMUstate");
    fmi2FreeInstanceTYPE *free_instance = (fmi2FreeInstanceTYPE *)dlsym(lib, "fmi2FreeInstance");
    fmi2DoStepTYPE *do_step = (fmi2DoStepTYPE *)dlsym(lib, "fmi2DoStep");
    fmi2GetFMUstateTYPE *get_state = (fmi2GetFMUstateTYPE *)dlsym(lib, "fmi2GetFMUstate");
    fmi2SetFMUstateTYPE *set_state = (fmi2SetFMUstateTYPE *)dlsym(lib, "fmi2SetFMUstate");
    /* instantiate .. exitInitializationMode: the set-up (assembly, step-size table) */
    t0 = now();
    for (k = 0; k < 100; k++) {
        c = instantiate("bench", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
        if (!c) return 2;
        setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        enter(c);
        if (exit_(c) != fmi2OK) return 2;
        free_instance(c);
    }
    printf("instantiate_ms %.4f\n", 1e3 * (now() - t0) / 100);
    c = instantiate("bench", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
    if (!c) return 2;
    setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    enter(c);
    exit_(c);
    fmi2FMUstate start = NULL;
    get_state(c, &start);
    /* five alternating rounds, best of each: the machine is noisy */
    for (k = 0; k < 5; k++) {
        double s0[6 * N] = {0.01, 0.01, 0.01, 0.01};
        memcpy(s, s0, sizeof s);
        t0 = now();
        for (i = 0; i < steps; i++)
            if (gl_step(s, u, dt, M, work, out)) return 4;
        t_kernel = (now() - t0) / steps;
        set_state(c, start);
        t0 = now();
        for (i = 0; i < steps; i++)
            if (do_step(c, i * dt, dt, fmi2True) != fmi2OK) return 4;
        t_fmi = (now() - t0) / steps;
        if (t_kernel < best_k) best_k = t_kernel;
        if (t_fmi < best_f) best_f = t_fmi;
    }
    printf("kernel_step_us %.4f\nfmi2DoStep_us %.4f\noverhead_us %.4f\n", 1e6 * best_k, 1e6 * best_f,
           1e6 * (best_f - best_k));
    free_state(c, &start);
    free_instance(c);
    dlclose(lib);
    free(M); free(work); free(jac); free(awork);
    return 0;
}
