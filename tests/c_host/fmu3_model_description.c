/*
 * fmu3_model_description.c - the FMI 3.0 C host's reading of modelDescription.xml
 * (fmu3_host.c): a plain text scan of start tags and their attributes, enough for the
 * project's generated XML: fmiVersion, instantiationToken, the CoSimulation
 * modelIdentifier, and a Float64's valueReference and <Dimension start="N"/> by name.
 * No entities are decoded (names, identifiers and tokens here have none).
 */
#define _XOPEN_SOURCE 700
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu3_host.h"

/* (fmu3_host.h) */
char *dup_string(const char *s, size_t n)
{
    char *d = malloc(n + 1);
    if (d == NULL) { fprintf(stderr, "fmu3_host: out of memory\n"); exit(1); }
    memcpy(d, s, n);
    d[n] = '\0';
    return d;
}

static char *read_file(const char *path)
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

static int is_space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; }

/* The '>' that ends the start tag at `tag` (quotes respected), or NULL; *empty: "/>". */
static const char *tag_end(const char *tag, int *empty)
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

/* The value of attribute `attr` of the start tag at `tag` (which begins with '<'), read
 * attribute by attribute (so that text inside another attribute's value cannot match);
 * NULL when absent. No entities are decoded (names and tokens here have none). */
static char *tag_attribute(const char *tag, const char *attr)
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
        if (len == n && strncmp(name, attr, n) == 0) return dup_string(p + 1, (size_t)(close - p - 1));
        p = close + 1;
    }
}

/* The first start tag named `name` ("<name" followed by white space, '>' or '/') from xml. */
static const char *find_tag(const char *xml, const char *name)
{
    size_t n = strlen(name);
    const char *p = xml;
    while ((p = strchr(p, '<')) != NULL) {
        if (strncmp(p + 1, name, n) == 0 && strchr(" \t\r\n/>", p[1 + n]) != NULL) return p;
        p++;
    }
    return NULL;
}

/* The size of the array variable whose start tag ends at `end` (unless empty, "/>"):
 * the product of its <Dimension start="N"/> children; 0 for a scalar, (size_t)-1 when a
 * dimension has no fixed start (a structural parameter: not supported here). */
static size_t array_size(const char *end, int empty)
{
    const char *close, *p = end;
    size_t size = 1;
    int dims = 0;
    if (empty) return 0;
    close = strstr(end, "</");
    while ((p = find_tag(p, "Dimension")) != NULL && close != NULL && p < close) {
        char *start = tag_attribute(p, "start");
        unsigned long n;
        char *rest;
        if (start == NULL) return (size_t)-1;
        errno = 0;
        n = strtoul(start, &rest, 10);
        if (errno || *rest || rest == start) { free(start); return (size_t)-1; }
        free(start);
        size *= (size_t)n;
        dims++;
        p++;
    }
    return dims ? size : 0;
}

/* (fmu3_host.h) */
int lookup_variable(const Fmu *fmu, const char *token, int want_array, Var *v)
{
    const char *p = find_tag(fmu->xml, "ModelVariables");
    const char *stop = p ? strstr(p, "</ModelVariables>") : NULL;
    if (p == NULL || stop == NULL) {
        fprintf(stderr, "fmu3_host: %s: modelDescription.xml has no <ModelVariables>\n", fmu->id);
        return 1;
    }
    for (p++; (p = strchr(p, '<')) != NULL && p < stop; p++) {
        char *vname, *vref;
        const char *end;
        int empty = 0;
        size_t kind_len, size;
        if (p[1] == '/' || p[1] == '!' || p[1] == '?') continue;
        vname = tag_attribute(p, "name");
        if (vname == NULL || strcmp(vname, token) != 0) { free(vname); continue; }
        vref = tag_attribute(p, "valueReference");
        end = tag_end(p, &empty);
        kind_len = strcspn(p + 1, " \t\r\n/>");
        if (vref == NULL || end == NULL) {
            fprintf(stderr, "fmu3_host: %s: variable '%s': no valueReference\n", fmu->id, vname);
            free(vname); free(vref);
            return 1;
        }
        if (kind_len != 7 || strncmp(p + 1, "Float64", 7) != 0) {
            fprintf(stderr, "fmu3_host: %s: variable '%s' is a <%.*s>, not a <Float64> (only Float64 is "
                    "supported)\n", fmu->id, vname, (int)kind_len, p + 1);
            free(vname); free(vref);
            return 1;
        }
        size = array_size(end, empty);
        if (size == (size_t)-1 || (want_array && size == 0) || (!want_array && size != 0)) {
            fprintf(stderr, "fmu3_host: %s: variable '%s' %s\n", fmu->id, vname,
                    size == (size_t)-1 ? "has a dimension without a fixed start (not supported)"
                    : want_array ? "is a scalar: use --get" : "is an array: use --get-array");
            free(vname); free(vref);
            return 1;
        }
        v->vr = (fmi3ValueReference)strtoul(vref, NULL, 10);
        v->name = vname;
        v->n = want_array ? size : 1;
        v->array = want_array;
        free(vref);
        return 0;
    }
    fprintf(stderr, "fmu3_host: %s: no variable '%s' in modelDescription.xml\n", fmu->id, token);
    return 1;
}

/* (fmu3_host.h) */
int open_fmu_dir(Fmu *fmu, const char *dir_arg)
{
    char *path, *version;
    const char *tag;
    fmu->dir = realpath(dir_arg, NULL);
    if (fmu->dir == NULL) { fprintf(stderr, "fmu3_host: no such directory '%s'\n", dir_arg); return 1; }
    path = malloc(strlen(fmu->dir) + sizeof("/modelDescription.xml"));
    if (path == NULL) return 1;
    sprintf(path, "%s/modelDescription.xml", fmu->dir);
    fmu->xml = read_file(path);
    if (fmu->xml == NULL) { fprintf(stderr, "fmu3_host: cannot read %s\n", path); free(path); return 1; }
    free(path);
    tag = find_tag(fmu->xml, "fmiModelDescription");
    version = tag ? tag_attribute(tag, "fmiVersion") : NULL;
    if (version == NULL || strncmp(version, "3.", 2) != 0) {
        fprintf(stderr, "fmu3_host: %s/modelDescription.xml: fmiVersion '%s' is not 3.x\n", fmu->dir,
                version ? version : "(none)");
        free(version);
        return 1;
    }
    free(version);
    fmu->token = tag_attribute(tag, "instantiationToken");
    tag = find_tag(fmu->xml, "CoSimulation");
    fmu->id = tag ? tag_attribute(tag, "modelIdentifier") : NULL;
    if (fmu->token == NULL || fmu->id == NULL) {
        fprintf(stderr, "fmu3_host: %s/modelDescription.xml: no instantiationToken or no CoSimulation "
                "modelIdentifier\n", fmu->dir);
        return 1;
    }
    return 0;
}
