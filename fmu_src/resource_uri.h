/*
 * The local directory named by fmi2Instantiate's fmuResourceLocation, a file URI:
 * file:///a/b, file:/a/b or file://localhost/a/b, with %XX escapes decoded.
 * Kept apart from the FMI layer so that a fuzz target can link it alone.
 */
#ifndef QUARTERBIKE_RESOURCE_URI_H
#define QUARTERBIKE_RESOURCE_URI_H

#include <stddef.h>

typedef void *(*UriAllocate)(size_t count, size_t size);  /* calloc-shaped */

typedef enum {
    RESOURCE_URI_OK,         /* *path holds the decoded path, allocated with allocate */
    RESOURCE_URI_NOT_FILE,   /* NULL or not a file: URI; the FMU then has no resource directory */
    RESOURCE_URI_MALFORMED,  /* a '%' not followed by two hex digits, or an escaped NUL byte */
    RESOURCE_URI_NO_MEMORY
} ResourceUriStatus;

/* Decode uri into a newly allocated path. *path is NULL unless RESOURCE_URI_OK. */
ResourceUriStatus resource_uri_to_path(const char *uri, UriAllocate allocate, char **path);

#endif
