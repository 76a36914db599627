/* Fuzz target: the resource-URI decoder, checked against the rules it must follow. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "resource_uri.h"

static int is_hex(char c)
{
    return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f') || (c >= 'A' && c <= 'F');
}

/* Independent statement of the rule: every '%' starts two hex digits, never "00".
 * Returns the number of escapes, or -1 if one is malformed. */
static long count_valid_escapes(const char *text)
{
    long count = 0;
    for (size_t i = 0; text[i]; i++) {
        if (text[i] != '%') continue;
        if (!is_hex(text[i + 1]) || !is_hex(text[i + 2])) return -1;
        if (text[i + 1] == '0' && text[i + 2] == '0') return -1;
        count++;
        i += 2;
    }
    return count;
}

static void violated(const char *rule, const char *uri)
{
    fprintf(stderr, "fuzz_resource_uri: %s for URI '%s'\n", rule, uri);
    abort();
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char *uri = malloc(size + 1);  /* FMI hands over C strings: cut at the first NUL */
    if (!uri) return 0;
    memcpy(uri, data, size);
    uri[size] = '\0';
    char *path = NULL;
    const ResourceUriStatus status = resource_uri_to_path(uri, calloc, &path);
    const int is_file = strncmp(uri, "file:", 5) == 0;
    const long escapes = count_valid_escapes(uri);
    if (status != RESOURCE_URI_OK && path) violated("a path is returned with an error", uri);
    if (!is_file && status != RESOURCE_URI_NOT_FILE) violated("a non-file URI is not NOT_FILE", uri);
    if (is_file && escapes < 0 && status != RESOURCE_URI_MALFORMED) violated("a malformed escape is accepted", uri);
    if (is_file && escapes >= 0 && status != RESOURCE_URI_OK) violated("a valid file URI is refused", uri);
    if (status == RESOURCE_URI_OK) {
        /* Each escape shrinks three characters to one byte; the prefix goes, never grows. */
        if (strlen(path) + 2 * (size_t)escapes > strlen(uri) - 5) violated("the path is too long", uri);
        free(path);
    }
    free(uri);
    return 0;
}
