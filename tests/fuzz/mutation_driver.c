/*
 * A main() for fuzz targets where libFuzzer is not available (gcc): replays the corpus,
 * then mutates corpus entries with a seeded PRNG until the time or run budget is spent.
 * Build with -fsanitize=address,undefined -fno-sanitize-recover=all; before a sanitizer
 * reports a crash, the input is saved into the crash directory. A run whose allocations
 * do not balance is checked for leaks at once, so a leak is pinned to its input.
 *
 * Usage: driver [--seconds S] [--runs N] [--seed K] [--max-len L] [--crash-dir D] PATH...
 * PATHs are corpus directories or single input files. The last line printed is
 * "executions N crashes C leaks L seconds S".
 */
#define _POSIX_C_SOURCE 200809L
#include <dirent.h>
#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>

#include <sanitizer/common_interface_defs.h>
#include <sanitizer/lsan_interface.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
/* From <sanitizer/allocator_interface.h>, which gcc does not install; libasan has it. */
int __sanitizer_install_malloc_and_free_hooks(void (*malloc_hook)(const volatile void *, size_t),
                                              void (*free_hook)(const volatile void *));

typedef struct {
    uint8_t *data;
    size_t size;
} Input;

typedef struct {
    Input *items;
    size_t count, capacity;
} Corpus;

typedef struct {
    double seconds;
    unsigned long long max_runs;
    uint64_t seed;
    size_t max_len;
    const char *crash_dir;
} Options;

static void *checked(void *pointer)
{
    if (!pointer) {
        fprintf(stderr, "mutation_driver: out of memory\n");
        exit(2);
    }
    return pointer;
}

/* ---- Saving the input that is running when the process dies ----------------------- */

static const uint8_t *running_data;
static size_t running_size;
static const char *crash_dir;

static uint64_t fnv1a(const uint8_t *data, size_t size)
{
    uint64_t hash = 14695981039346656037ULL;
    for (size_t i = 0; i < size; i++) hash = (hash ^ data[i]) * 1099511628211ULL;
    return hash;
}

static void save_running_input(const char *kind)
{
    if (!crash_dir || !running_data) return;
    mkdir(crash_dir, 0777);  /* may exist already */
    char path[4096];
    snprintf(path, sizeof path, "%s/%s-%016llx", crash_dir, kind,
             (unsigned long long)fnv1a(running_data, running_size));
    FILE *file = fopen(path, "wb");
    if (!file) {
        fprintf(stderr, "mutation_driver: cannot save the input to %s: %s\n", path, strerror(errno));
        return;
    }
    fwrite(running_data, 1, running_size, file);
    fclose(file);
    fprintf(stderr, "mutation_driver: input saved to %s\n", path);
}

static void on_death(void) { save_running_input("crash"); }

/* ---- Leak checks: allocations counted by the sanitizer's hooks --------------------- */

static volatile long long allocations, releases;

static void count_allocation(const volatile void *pointer, size_t size)
{
    (void)pointer; (void)size;
    allocations++;
}

static void count_release(const volatile void *pointer)
{
    (void)pointer;
    releases++;
}

/* Run one input; returns 1 if it leaked (and saves it). */
static int execute(const uint8_t *data, size_t size)
{
    /* A private copy, so that reading past the end is caught by the sanitizer. */
    uint8_t *copy = checked(malloc(size ? size : 1));
    if (size) memcpy(copy, data, size);
    running_data = copy;
    running_size = size;
    const long long balance = allocations - releases;
    LLVMFuzzerTestOneInput(copy, size);
    int leaked = 0;
    if (allocations - releases != balance && __lsan_do_recoverable_leak_check()) {
        save_running_input("leak");
        leaked = 1;
    }
    running_data = NULL;
    free(copy);
    return leaked;
}

/* ---- The corpus -------------------------------------------------------------------- */

static void add_input(Corpus *corpus, uint8_t *data, size_t size)
{
    if (corpus->count == corpus->capacity) {
        corpus->capacity = corpus->capacity ? 2 * corpus->capacity : 64;
        corpus->items = checked(realloc(corpus->items, corpus->capacity * sizeof(Input)));
    }
    corpus->items[corpus->count++] = (Input){data, size};
}

static int read_input(const char *path, Corpus *corpus, size_t max_len)
{
    FILE *file = fopen(path, "rb");
    if (!file) return 0;
    uint8_t *data = checked(malloc(max_len ? max_len : 1));
    const size_t size = fread(data, 1, max_len, file);
    fclose(file);
    add_input(corpus, data, size);
    return 1;
}

static int compare_names(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

/* Every regular file of the directory, in name order so that runs are repeatable. */
static void read_directory(const char *directory, Corpus *corpus, size_t max_len)
{
    DIR *dir = opendir(directory);
    if (!dir) return;
    char **names = NULL;
    size_t count = 0, capacity = 0;
    for (struct dirent *entry; (entry = readdir(dir));) {
        if (entry->d_name[0] == '.') continue;
        if (count == capacity) {
            capacity = capacity ? 2 * capacity : 64;
            names = checked(realloc(names, capacity * sizeof *names));
        }
        names[count++] = checked(strdup(entry->d_name));
    }
    closedir(dir);
    if (count) qsort(names, count, sizeof *names, compare_names);  /* qsort(NULL, 0) is undefined */
    for (size_t i = 0; i < count; i++) {
        char path[4096];
        struct stat info;
        snprintf(path, sizeof path, "%s/%s", directory, names[i]);
        if (stat(path, &info) == 0 && S_ISREG(info.st_mode)) read_input(path, corpus, max_len);
        free(names[i]);
    }
    free(names);
}

static void read_path(const char *path, Corpus *corpus, size_t max_len)
{
    struct stat info;
    if (stat(path, &info) != 0) {
        fprintf(stderr, "mutation_driver: no such corpus path %s (skipped)\n", path);
        return;
    }
    if (S_ISDIR(info.st_mode)) read_directory(path, corpus, max_len);
    else read_input(path, corpus, max_len);
}

/* ---- Mutations --------------------------------------------------------------------- */

static uint64_t splitmix64(uint64_t *state)
{
    uint64_t z = (*state += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

static size_t below(uint64_t *rng, size_t n) { return n ? (size_t)(splitmix64(rng) % n) : 0; }

static const uint8_t INTERESTING_BYTES[] = {0, 1, 0x7f, 0x80, 0xff, '\n', '\r', ' ', ',', '.', '-',
                                            '+', 'e', '0', '9', '%', '/', 0xef, 0xbb, 0xbf};
/* Generic text tokens that a byte at a time rarely assembles. */
static const char *const TOKENS[] = {"nan", "inf", "-inf", "1e308", "1e-308", "1e-320", "0x1p3",
                                     "\r\n", "\xef\xbb\xbf", "%00", "%2", "%25", "%zz",
                                     "file:", "file://localhost/", "file:///", "9999999999999999999"};

/* A buffer of capacity max_len holding one input being mutated. */
typedef struct {
    uint8_t *data;
    size_t size, max_len;
} Buffer;

static void insert_bytes(Buffer *b, size_t at, const uint8_t *bytes, size_t count)
{
    if (count > b->max_len - b->size) count = b->max_len - b->size;
    memmove(b->data + at + count, b->data + at, b->size - at);
    memcpy(b->data + at, bytes, count);
    b->size += count;
}

static void erase_bytes(Buffer *b, size_t at, size_t count)
{
    memmove(b->data + at, b->data + at + count, b->size - at - count);
    b->size -= count;
}

static void mutate_once(Buffer *b, const Corpus *corpus, uint64_t *rng)
{
    const size_t at = below(rng, b->size + 1);
    switch (below(rng, 8)) {
    case 0:  /* flip a bit */
        if (b->size) b->data[below(rng, b->size)] ^= (uint8_t)(1u << below(rng, 8));
        break;
    case 1:  /* overwrite a byte with an interesting value */
        if (b->size) b->data[below(rng, b->size)] = INTERESTING_BYTES[below(rng, sizeof INTERESTING_BYTES)];
        break;
    case 2: {  /* insert a random byte */
        const uint8_t byte = (uint8_t)splitmix64(rng);
        insert_bytes(b, at, &byte, 1);
        break;
    }
    case 3:  /* delete a chunk */
        if (at < b->size) erase_bytes(b, at, 1 + below(rng, b->size - at < 16 ? b->size - at : 16));
        break;
    case 4: {  /* duplicate a chunk elsewhere */
        if (!b->size) break;
        const size_t from = below(rng, b->size), count = 1 + below(rng, b->size - from);
        uint8_t chunk[64];
        const size_t n = count < sizeof chunk ? count : sizeof chunk;
        memcpy(chunk, b->data + from, n);
        insert_bytes(b, at, chunk, n);
        break;
    }
    case 5: {  /* insert a token */
        const char *token = TOKENS[below(rng, sizeof TOKENS / sizeof TOKENS[0])];
        insert_bytes(b, at, (const uint8_t *)token, strlen(token));
        break;
    }
    case 6: {  /* crossover: keep a prefix, splice in another entry's tail */
        const Input *other = &corpus->items[below(rng, corpus->count)];
        const size_t from = below(rng, other->size + 1);
        b->size = at;
        insert_bytes(b, at, other->data + from, other->size - from);
        break;
    }
    default: {  /* overwrite a chunk with a chunk of another entry */
        const Input *other = &corpus->items[below(rng, corpus->count)];
        if (!other->size || at >= b->size) break;
        const size_t from = below(rng, other->size);
        size_t count = 1 + below(rng, other->size - from);
        if (count > b->size - at) count = b->size - at;
        memcpy(b->data + at, other->data + from, count);
        break;
    }
    }
}

static void mutate(Buffer *b, const Corpus *corpus, uint64_t *rng)
{
    const Input *base = &corpus->items[below(rng, corpus->count)];
    b->size = base->size < b->max_len ? base->size : b->max_len;
    memcpy(b->data, base->data, b->size);
    for (size_t k = 1 + below(rng, 4); k > 0; k--) mutate_once(b, corpus, rng);
}

/* ---- Main -------------------------------------------------------------------------- */

static double now_seconds(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static int parse_options(int argc, char **argv, Options *options, int *first_path)
{
    *options = (Options){.seconds = 0.0, .max_runs = 0, .seed = 1, .max_len = 4096, .crash_dir = NULL};
    int i = 1;
    for (; i < argc && strncmp(argv[i], "--", 2) == 0; i += 2) {
        if (i + 1 >= argc) return 0;
        const char *value = argv[i + 1];
        if (strcmp(argv[i], "--seconds") == 0) options->seconds = atof(value);
        else if (strcmp(argv[i], "--runs") == 0) options->max_runs = strtoull(value, NULL, 10);
        else if (strcmp(argv[i], "--seed") == 0) options->seed = strtoull(value, NULL, 10);
        else if (strcmp(argv[i], "--max-len") == 0) options->max_len = (size_t)strtoull(value, NULL, 10);
        else if (strcmp(argv[i], "--crash-dir") == 0) options->crash_dir = value;
        else return 0;
    }
    *first_path = i;
    return options->max_len > 0;
}

int main(int argc, char **argv)
{
    Options options;
    int first_path;
    if (!parse_options(argc, argv, &options, &first_path)) {
        fprintf(stderr, "usage: %s [--seconds S] [--runs N] [--seed K] [--max-len L] "
                        "[--crash-dir D] CORPUS_DIR_OR_FILE...\n", argv[0]);
        return 2;
    }
    crash_dir = options.crash_dir;
    __sanitizer_set_death_callback(on_death);
    __sanitizer_install_malloc_and_free_hooks(count_allocation, count_release);

    Corpus corpus = {0};
    for (int i = first_path; i < argc; i++) read_path(argv[i], &corpus, options.max_len);
    const size_t replayed = corpus.count;
    if (corpus.count == 0) add_input(&corpus, checked(malloc(1)), 0);

    const double start = now_seconds();
    unsigned long long executions = 0;
    int leaks = 0;
    for (size_t i = 0; i < replayed && !leaks; i++, executions++)
        leaks = execute(corpus.items[i].data, corpus.items[i].size);

    Buffer buffer = {checked(malloc(options.max_len)), 0, options.max_len};
    uint64_t rng = options.seed;
    unsigned long long fuzzed = 0;
    /* Both budgets 0: replay only; otherwise stop at whichever is spent first. */
    const int fuzzing = options.max_runs > 0 || options.seconds > 0.0;
    while (fuzzing && !leaks && (options.max_runs == 0 || fuzzed < options.max_runs)
           && (options.seconds <= 0.0 || now_seconds() - start < options.seconds)) {
        mutate(&buffer, &corpus, &rng);
        leaks = execute(buffer.data, buffer.size);
        fuzzed++;
        executions++;
    }
    printf("replayed %zu inputs\n", replayed);
    printf("executions %llu crashes 0 leaks %d seconds %.1f\n", executions, leaks, now_seconds() - start);

    free(buffer.data);
    for (size_t i = 0; i < corpus.count; i++) free(corpus.items[i].data);
    free(corpus.items);
    return leaks ? 1 : 0;
}
