#include <string.h>

#include "resource_uri.h"

static int hex_value(char c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* The path part after "file:": the authority is empty or "localhost". */
static const char *path_part(const char *uri)
{
    const char *p = uri + 5;
    if (strncmp(p, "//localhost/", 12) == 0) p += 11;
    else if (strncmp(p, "///", 3) == 0) p += 2;
#ifdef _WIN32
    if (p[0] == '/' && p[1] && p[2] == ':') p++;  /* /C:/x is the drive path C:/x */
#endif
    return p;
}

/* Value of the escape "%XX" at text (text[0] == '%'), or -1 when it is not two hex
 * digits or encodes NUL (which would silently cut the path short). Reads no further
 * than the string's terminating NUL: "%2" at the end is malformed. */
static int escaped_byte(const char *text)
{
    const int high = hex_value(text[1]);
    const int low = high < 0 ? -1 : hex_value(text[2]);
    if (low < 0) return -1;
    const int byte = 16 * high + low;
    return byte == 0 ? -1 : byte;
}

static int escapes_are_valid(const char *text)
{
    for (const char *c = strchr(text, '%'); c; c = strchr(c + 3, '%'))
        if (escaped_byte(c) < 0) return 0;
    return 1;
}

/* Decode text, whose escapes are valid, into out (at least strlen(text) + 1 bytes). */
static void decode_escapes(const char *text, char *out)
{
    size_t j = 0;
    for (size_t i = 0; text[i]; i++) {
        if (text[i] == '%') {
            out[j++] = (char)escaped_byte(text + i);
            i += 2;
        } else {
            out[j++] = text[i];
        }
    }
    out[j] = '\0';
}

ResourceUriStatus resource_uri_to_path(const char *uri, UriAllocate allocate, char **path)
{
    *path = NULL;
    if (!uri || strncmp(uri, "file:", 5) != 0) return RESOURCE_URI_NOT_FILE;
    const char *p = path_part(uri);
    if (!escapes_are_valid(p)) return RESOURCE_URI_MALFORMED;
    char *decoded = allocate(strlen(p) + 1, 1);
    if (!decoded) return RESOURCE_URI_NO_MEMORY;
    decode_escapes(p, decoded);
    *path = decoded;
    return RESOURCE_URI_OK;
}
