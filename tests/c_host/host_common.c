/*
 * host_common.c - the FMI-version-independent part of the two C hosts (fmu_host.c for
 * FMI 2.0, fmu3_host.c for FMI 3.0); what each function does is in host_common.h.
 */
#define _XOPEN_SOURCE 700
#include <dlfcn.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "host_common.h"

const char *host_name = "host";

/* ---- memory and text ------------------------------------------------------------------ */

char *host_dup_string(const char *s, size_t n)
{
    char *d = malloc(n + 1);
    if (d == NULL) { fprintf(stderr, "%s: out of memory\n", host_name); exit(1); }
    memcpy(d, s, n);
    d[n] = '\0';
    return d;
}

char *host_read_file(const char *path)
{
    FILE *f = fopen(path, "rb");
    long n;
    char *text;
    if (f == NULL) return NULL;
    if (fseek(f, 0, SEEK_END) != 0 || (n = ftell(f)) < 0 || fseek(f, 0, SEEK_SET) != 0) {
        fclose(f);
        return NULL;
    }
    text = malloc((size_t)n + 1);
    if (text == NULL || fread(text, 1, (size_t)n, f) != (size_t)n) {
        free(text);
        fclose(f);
        return NULL;
    }
    text[n] = '\0';
    fclose(f);
    return text;
}

/* ---- modelDescription.xml ------------------------------------------------------------- */

static int is_space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; }

const char *host_find_tag(const char *xml, const char *name)
{
    size_t n = strlen(name);
    const char *p = xml;
    while ((p = strchr(p, '<')) != NULL) {
        if (strncmp(p + 1, name, n) == 0 && strchr(" \t\r\n/>", p[1 + n]) != NULL) return p;
        p++;
    }
    return NULL;
}

const char *host_tag_end(const char *tag, int *empty)
{
    const char *p = tag + 1;
    while (*p && *p != '>') {
        if (*p == '"' || *p == '\'') {
            p = strchr(p + 1, *p);
            if (p == NULL) return NULL;
        }
        p++;
    }
    if (*p != '>') return NULL;
    if (empty) *empty = p[-1] == '/';
    return p;
}

char *host_tag_attribute(const char *tag, const char *attr)
{
    const char *p = tag + 1;
    size_t n = strlen(attr);
    while (*p && !is_space(*p) && *p != '>' && *p != '/') p++; /* the element's name */
    for (;;) {
        const char *name, *close;
        size_t len;
        char quote;
        while (is_space(*p)) p++;
        if (*p == '\0' || *p == '>' || *p == '/') return NULL;
        name = p;
        while (*p && !is_space(*p) && *p != '=' && *p != '>' && *p != '/') p++;
        len = (size_t)(p - name);
        while (is_space(*p)) p++;
        if (*p != '=') return NULL;
        p++;
        while (is_space(*p)) p++;
        quote = *p;
        if (quote != '"' && quote != '\'') return NULL;
        close = strchr(p + 1, quote);
        if (close == NULL) return NULL;
        if (len == n && strncmp(name, attr, n) == 0) return host_dup_string(p + 1, (size_t)(close - p - 1));
        p = close + 1;
    }
}

char *host_real_dir(const char *dir_arg)
{
    char *dir = realpath(dir_arg, NULL);
    if (dir == NULL) fprintf(stderr, "%s: no such directory '%s'\n", host_name, dir_arg);
    return dir;
}

int host_read_model_description(const char *dir_arg, char **dir, char **xml)
{
    char *path;
    *dir = host_real_dir(dir_arg);
    if (*dir == NULL) return 1;
    path = malloc(strlen(*dir) + sizeof("/modelDescription.xml"));
    if (path == NULL) return 1;
    sprintf(path, "%s/modelDescription.xml", *dir);
    *xml = host_read_file(path);
    if (*xml == NULL) { fprintf(stderr, "%s: cannot read %s\n", host_name, path); free(path); return 1; }
    free(path);
    return 0;
}

/* ---- command line --------------------------------------------------------------------- */

int host_parse_long(const char *text, long *value, const char *what)
{
    char *end;
    errno = 0;
    *value = strtol(text, &end, 10);
    if (errno || *end || end == text) { fprintf(stderr, "%s: bad %s '%s'\n", host_name, what, text); return 1; }
    return 0;
}

int host_parse_double(const char *text, double *value, const char *what)
{
    char *end;
    errno = 0;
    *value = strtod(text, &end);
    if (errno || *end || end == text) { fprintf(stderr, "%s: bad %s '%s'\n", host_name, what, text); return 1; }
    return 0;
}

void host_default_settings(HostSettings *s)
{
    s->n_steps = 40;
    s->h = 0.05;
    s->instances = 2;
    s->state_at = -2; /* default: n_steps / 2 */
    s->rerun = -1;    /* default: min(10, n_steps - state_at) */
}

/* One of the shared options with a value: 0 done, 1 error, -1 not one of them. */
static int shared_option(HostSettings *s, const char *a, const char *value)
{
    long number;
    if (strcmp(a, "--steps") == 0) return host_parse_long(value, &s->n_steps, "--steps") || s->n_steps < 0;
    if (strcmp(a, "--step") == 0) return host_parse_double(value, &s->h, "--step") || !(s->h > 0.0);
    if (strcmp(a, "--instances") == 0) {
        if (host_parse_long(value, &number, "--instances") || number < 1 || number > MAX_INSTANCES) return 1;
        s->instances = (int)number;
        return 0;
    }
    if (strcmp(a, "--state-at") == 0) return host_parse_long(value, &s->state_at, "--state-at");
    if (strcmp(a, "--rerun") == 0) return host_parse_long(value, &s->rerun, "--rerun") || s->rerun < 1;
    return -1;
}

int host_parse_options(HostSettings *s, int argc, char **argv, HostOption host_option, void *host)
{
    int i, rc;
    for (i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *value = i + 1 < argc ? argv[i + 1] : NULL;
        if (strcmp(a, "--log") == 0) { s->logging_on = 1; continue; }
        if (strcmp(a, "--lazy") == 0) { s->lazy = 1; continue; }
        if (value == NULL) {
            fprintf(stderr, "%s: %s needs a value (see the usage in %s.c)\n", host_name, a, host_name);
            return 1;
        }
        i++;
        rc = host_option(host, a, value);
        if (rc < 0) rc = shared_option(s, a, value);
        if (rc < 0) {
            fprintf(stderr, "%s: unknown option %s (see the usage in %s.c)\n", host_name, a, host_name);
            return 1;
        }
        if (rc) return 1;
    }
    return 0;
}

int host_finish_settings(HostSettings *s, int n_fmus)
{
    if (n_fmus == 0) { fprintf(stderr, "%s: no --fmu given\n", host_name); return 1; }
    if (s->state_at == -2) s->state_at = s->n_steps / 2;
    if (s->state_at >= 0) {
        if (s->rerun < 0) s->rerun = s->n_steps - s->state_at < 10 ? s->n_steps - s->state_at : 10;
        if (s->state_at > s->n_steps || s->state_at + s->rerun > s->n_steps || s->rerun < 1) {
            fprintf(stderr, "%s: --state-at %ld --rerun %ld does not fit in %ld steps\n", host_name, s->state_at,
                    s->rerun, s->n_steps);
            return 1;
        }
    }
    return 0;
}

int host_check_set_values(const char *name, int n_values, int instances)
{
    if (n_values <= instances) return 0;
    fprintf(stderr, "%s: --set %s has more values than instances\n", host_name, name);
    return 1;
}

int host_for_each_item(const char *list, int (*each)(void *ctx, const char *item), void *ctx)
{
    const char *p = list;
    while (*p) {
        const char *comma = strchr(p, ',');
        size_t n = comma ? (size_t)(comma - p) : strlen(p);
        char *item = host_dup_string(p, n);
        int rc = each(ctx, item);
        free(item);
        if (rc) return rc;
        p += n;
        if (*p == ',') p++;
    }
    return 0;
}

int host_split_assignment(const char *assignment, char **name, const char **values)
{
    const char *eq = strchr(assignment, '=');
    if (eq == NULL) {
        fprintf(stderr, "%s: --set needs NAME=VALUE, got '%s'\n", host_name, assignment);
        return 1;
    }
    *name = host_dup_string(assignment, (size_t)(eq - assignment));
    *values = eq + 1;
    return 0;
}

int host_parse_set_values(const char *list, double values[MAX_INSTANCES], int *n_values)
{
    const char *p = list;
    *n_values = 0;
    for (;;) {
        const char *comma = strchr(p, ',');
        size_t n = comma ? (size_t)(comma - p) : strlen(p);
        char *number = host_dup_string(p, n);
        int bad = *n_values == MAX_INSTANCES || host_parse_double(number, &values[*n_values], "--set value");
        free(number);
        if (bad) return 1;
        ++*n_values;
        if (comma == NULL) return 0;
        p = comma + 1;
    }
}

/* ---- loading -------------------------------------------------------------------------- */

void *host_resolve(void *lib, const char *name, int required)
{
    void *f;
    dlerror();
    f = dlsym(lib, name);
    if (f == NULL && required) fprintf(stderr, "%s: the FMU binary lacks %s: %s\n", host_name, name, dlerror());
    return f;
}

int host_open_library(const char *dir, const char *platform, const char *id, int lazy, char **so_path,
                      void **lib)
{
    *so_path = malloc(strlen(dir) + strlen(platform) + strlen(id) + sizeof("/binaries//.so"));
    if (*so_path == NULL) { fprintf(stderr, "%s: out of memory\n", host_name); return 1; }
    sprintf(*so_path, "%s/binaries/%s/%s.so", dir, platform, id);
    *lib = dlopen(*so_path, (lazy ? RTLD_LAZY : RTLD_NOW) | RTLD_LOCAL);
    if (*lib == NULL) {
        fprintf(stderr, "%s: cannot load %s: %s\n", host_name, *so_path, dlerror());
        return 3;
    }
    return 0;
}

void host_close_library(void *lib)
{
    if (lib != NULL && dlclose(lib) != 0) fprintf(stderr, "%s: dlclose: %s\n", host_name, dlerror());
}

char *host_instance_name(const char *id, int i)
{
    char *name = malloc(strlen(id) + 16);
    if (name != NULL) sprintf(name, "%s_%d", id, i + 1);
    return name;
}

/* ---- running -------------------------------------------------------------------------- */

int host_simulate(const HostSettings *s, int n_fmus, HostStep step, HostStateCheck state_check, HostReport report,
                  int print_time, void *host)
{
    long k = 0;
    int f, i, rc;
    while (k < s->n_steps) {
        if (k == s->state_at) {
            for (f = 0; f < n_fmus; f++)
                for (i = 0; i < s->instances; i++)
                    if ((rc = state_check(host, f, i)) != 0) return rc;
            k = s->state_at + s->rerun;
            continue;
        }
        for (f = 0; f < n_fmus; f++)
            for (i = 0; i < s->instances; i++)
                if ((rc = step(host, f, i, k)) != 0) return rc;
        k++;
    }
    if (print_time) printf("time = %.17g\n", (double)s->n_steps * s->h);
    for (f = 0; f < n_fmus; f++)
        if ((rc = report(host, f)) != 0) return rc;
    return 0;
}

/* ---- values --------------------------------------------------------------------------- */

/* "<name>" or "<name>[<element>]" of value j. */
static void print_name(size_t j, HostValueName value_name, const void *ctx)
{
    size_t element = 0;
    const char *name = value_name(ctx, j, &element);
    if (element) printf("%s[%lu]", name, (unsigned long)element);
    else fputs(name, stdout);
}

int host_compare_rerun(const char *instance, const char *what, long bytes, const double *a, const double *b,
                       long steps, long first, size_t n, HostValueName value_name, const void *ctx)
{
    long k;
    size_t j;
    for (k = 0; k < steps; k++) {
        for (j = 0; j < n; j++) {
            const double x = a[(size_t)k * n + j], y = b[(size_t)k * n + j];
            if (memcmp(&x, &y, sizeof x) != 0) {
                printf("%s: %s: DIFFERENT after step %ld: ", instance, what, first + k + 1);
                print_name(j, value_name, ctx);
                printf(" = %.17g, first run %.17g\n", y, x);
                return 4;
            }
        }
    }
    if (bytes >= 0)
        printf("%s: %s (%ld bytes): %ld steps x %lu values re-run bit-identical\n", instance, what, bytes, steps,
               (unsigned long)n);
    else
        printf("%s: %s: %ld steps x %lu values re-run bit-identical\n", instance, what, steps, (unsigned long)n);
    return 0;
}

void host_print_values(const char *instance, const double *values, size_t n, HostValueName value_name,
                       const void *ctx)
{
    size_t j;
    for (j = 0; j < n; j++) {
        printf("%s.", instance);
        print_name(j, value_name, ctx);
        printf(" = %.17g\n", values[j]);
    }
}
