/*
 * fmu3_model_description.c - the FMI 3.0 C host's reading of modelDescription.xml
 * (fmu3_host.c): a plain text scan of start tags and their attributes, enough for the
 * project's generated XML: fmiVersion, instantiationToken, the CoSimulation
 * modelIdentifier, and a Float64's valueReference and <Dimension start="N"/> by name.
 * No entities are decoded (names, identifiers and tokens here have none). The scan of
 * tags and attributes itself (host_find_tag, host_tag_attribute, host_tag_end) is in
 * host_common.c, shared with the FMI 2.0 host.
 */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu3_host.h"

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
    while ((p = host_find_tag(p, "Dimension")) != NULL && close != NULL && p < close) {
        char *start = host_tag_attribute(p, "start");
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
    const char *p = host_find_tag(fmu->xml, "ModelVariables");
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
        vname = host_tag_attribute(p, "name");
        if (vname == NULL || strcmp(vname, token) != 0) { free(vname); continue; }
        vref = host_tag_attribute(p, "valueReference");
        end = host_tag_end(p, &empty);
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
    char *version;
    const char *tag;
    if (host_read_model_description(dir_arg, &fmu->dir, &fmu->xml)) return 1;
    tag = host_find_tag(fmu->xml, "fmiModelDescription");
    version = tag ? host_tag_attribute(tag, "fmiVersion") : NULL;
    if (version == NULL || strncmp(version, "3.", 2) != 0) {
        fprintf(stderr, "fmu3_host: %s/modelDescription.xml: fmiVersion '%s' is not 3.x\n", fmu->dir,
                version ? version : "(none)");
        free(version);
        return 1;
    }
    free(version);
    fmu->token = host_tag_attribute(tag, "instantiationToken");
    tag = host_find_tag(fmu->xml, "CoSimulation");
    fmu->id = tag ? host_tag_attribute(tag, "modelIdentifier") : NULL;
    if (fmu->token == NULL || fmu->id == NULL) {
        fprintf(stderr, "fmu3_host: %s/modelDescription.xml: no instantiationToken or no CoSimulation "
                "modelIdentifier\n", fmu->dir);
        return 1;
    }
    return 0;
}
