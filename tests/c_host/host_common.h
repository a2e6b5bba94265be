/*
 * host_common.h - what the FMI 2.0 C host (fmu_host.c) and the FMI 3.0 one (fmu3_host.c,
 * fmu3_model_description.c) share, none of it tied to an FMI version (host_common.c):
 * memory and text helpers, the plain scan of modelDescription.xml's start tags, the
 * shared command-line options, loading a binary, the lockstep schedule with its state
 * check, and comparing and printing the --get values.
 *
 * Every message starts with host_name ("fmu_host" or "fmu3_host"), which each host's
 * main sets first. Return codes follow the hosts' usage comments: 1 bad arguments or
 * model description, 3 a library that cannot be loaded or lacks a function, 4 a state
 * check found a difference.
 */
#ifndef HOST_COMMON_H
#define HOST_COMMON_H

#include <stddef.h>

#define MAX_INSTANCES 8
#define MAX_FMUS 16
#define MAX_VARS 64

/* The program's name at the start of every message (set by main). */
extern const char *host_name;

/* ---- memory and text ------------------------------------------------------------------ */

/* A copy of s[0..n) with a terminating NUL (exits with 1 when out of memory). */
char *host_dup_string(const char *s, size_t n);

/* The whole file at path, NUL-terminated (owned), or NULL when it cannot be read. */
char *host_read_file(const char *path);

/* ---- modelDescription.xml: a plain scan of start tags and their attributes ----------- */

/* The first start tag named `name` ("<name" followed by white space, '>' or '/') from xml. */
const char *host_find_tag(const char *xml, const char *name);

/* The '>' that ends the start tag at `tag` (quotes respected), or NULL; *empty: "/>". */
const char *host_tag_end(const char *tag, int *empty);

/* The value of attribute `attr` of the start tag at `tag` (which begins with '<'), read
 * attribute by attribute (so that text inside another attribute's value cannot match);
 * owned, NULL when absent. No entities are decoded (names and tokens here have none). */
char *host_tag_attribute(const char *tag, const char *attr);

/* The absolute path of the folder dir_arg (owned), or NULL with "no such directory". */
char *host_real_dir(const char *dir_arg);

/* *dir: the absolute path of dir_arg, *xml: DIR/modelDescription.xml (both owned).
 * Returns 0 on success, else 1 with the reason on stderr. */
int host_read_model_description(const char *dir_arg, char **dir, char **xml);

/* ---- command line --------------------------------------------------------------------- */

/* The options both hosts take besides --fmu, --set and --get (see their usage comments). */
typedef struct {
    long n_steps, state_at, rerun; /* --steps, --state-at (-1: no check), --rerun */
    double h;                      /* --step [s] */
    int instances, logging_on, lazy;
} HostSettings;

/* A decimal integer / number; 1 with "bad <what> '<text>'" when text is not one. */
int host_parse_long(const char *text, long *value, const char *what);
int host_parse_double(const char *text, double *value, const char *what);

/* The defaults: 40 steps of 0.05 s, 2 instances, the state check at n_steps / 2. */
void host_default_settings(HostSettings *s);

/* An option of the host's own (--fmu DIR, --set, --get, ...) with its value: 0 done,
 * 1 error (reported), -1 not one of the host's options. */
typedef int (*HostOption)(void *host, const char *option, const char *value);

/* Parse argv[1..argc): --log, --lazy, --steps, --step, --instances, --state-at and
 * --rerun into s, every other option with its value through host_option. Returns 0 on
 * success, else 1 with the reason on stderr. */
int host_parse_options(HostSettings *s, int argc, char **argv, HostOption host_option, void *host);

/* After host_parse_options: at least one --fmu, and the state check's defaults and fit
 * (--state-at K --rerun R within --steps N). Returns 0 on success, else 1. */
int host_finish_settings(HostSettings *s, int n_fmus);

/* 1 with "--set NAME has more values than instances" when n_values > instances. */
int host_check_set_values(const char *name, int n_values, int instances);

/* Call each(ctx, item) for every item of the comma-separated list (stops at the first
 * nonzero result, which it returns). */
int host_for_each_item(const char *list, int (*each)(void *ctx, const char *item), void *ctx);

/* "NAME=V1[,V2..]": *name the NAME (owned), *values the text after '='. Returns 0, or 1
 * with "--set needs NAME=VALUE" when there is no '='. */
int host_split_assignment(const char *assignment, char **name, const char **values);

/* The comma-separated numbers of a --set into values[0..MAX_INSTANCES), their count in
 * *n_values. Returns 0, else 1 (a bad number, or more than MAX_INSTANCES). */
int host_parse_set_values(const char *list, double values[MAX_INSTANCES], int *n_values);

/* ---- loading -------------------------------------------------------------------------- */

/* One function of lib; "the FMU binary lacks NAME" when missing and required. */
void *host_resolve(void *lib, const char *name, int required);

/* *so_path = DIR/binaries/<platform>/<id>.so (owned) and *lib its dlopen handle
 * (RTLD_LAZY or RTLD_NOW, RTLD_LOCAL). Returns 0, 1 when out of memory, 3 when it cannot
 * be loaded. */
int host_open_library(const char *dir, const char *platform, const char *id, int lazy, char **so_path,
                      void **lib);

/* dlclose lib (when not NULL), reporting a failure on stderr. */
void host_close_library(void *lib);

/* "<id>_<i + 1>" (owned), or NULL when out of memory. */
char *host_instance_name(const char *id, int i);

/* ---- running -------------------------------------------------------------------------- */

/* One communication step of instance i of FMU f, from t = k h. Returns 0 or a return code. */
typedef int (*HostStep)(void *host, int f, int i, long k);
/* The state check of instance i of FMU f at step s->state_at; the instance ends at step
 * state_at + rerun. Returns 0 or a return code. */
typedef int (*HostStateCheck)(void *host, int f, int i);
/* The --get values of every instance of FMU f after the last step. Returns 0 or a return code. */
typedef int (*HostReport)(void *host, int f);

/* All s->n_steps steps of s->instances instances of each of n_fmus FMUs in lockstep, the
 * state check in place of steps state_at .. state_at + rerun - 1; then "time = <%.17g>"
 * (n_steps h) when print_time, and the report of every FMU. Returns 0 or the first
 * nonzero return code. */
int host_simulate(const HostSettings *s, int n_fmus, HostStep step, HostStateCheck state_check, HostReport report,
                  int print_time, void *host);

/* ---- values --------------------------------------------------------------------------- */

/* The name of value j of a record (the --get values, in order): the variable's name, and
 * *element 0 for a scalar, else the 1-based element of an array. */
typedef const char *(*HostValueName)(const void *ctx, size_t j, size_t *element);

/* Compare the records a (first run) and b (re-run) of `steps` steps from step `first`,
 * n values a step, bit by bit. Same: prints "<instance>: <what>[ (<bytes> bytes)]: <steps>
 * steps x <n> values re-run bit-identical" (bytes < 0: no size) and returns 0; else prints
 * the first difference and returns 4. */
int host_compare_rerun(const char *instance, const char *what, long bytes, const double *a, const double *b,
                       long steps, long first, size_t n, HostValueName value_name, const void *ctx);

/* "<instance>.<name> = <%.17g>" ("<instance>.<name>[<element>] = ..." for an array
 * element) for values[0..n). */
void host_print_values(const char *instance, const double *values, size_t n, HostValueName value_name,
                       const void *ctx);

#endif
