/* fuzz_http's parts, shared: the byte buffer, the daemons under test and their seeds
 * (fuzz_http_daemons.c), a connection and its answers (fuzz_http_answers.c), the input read
 * byte by byte (fuzz_http.c), the request and body generators (fuzz_http_request.c,
 * fuzz_http_bodies.c). fuzz_http.c's opening comment says what an input is. */
#ifndef FUZZ_HTTP_H
#define FUZZ_HTTP_H

#include <limits.h>
#include <pthread.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#ifndef FUZZ_WORKER
#error "FUZZ_WORKER (the path of vitrined-worker) is set by meson"
#endif
#ifndef FUZZ_SOURCE_ROOT
#error "FUZZ_SOURCE_ROOT is set by meson"
#endif

int vtd_main(int argc, char **argv);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define NDAEMONS 2
#define TOKEN    "fuzz-token-0123456789"
#define MAXREQ   3
#define ID_LEN   26

/* ---- Buffers (fuzz_http_daemons.c) ---------------------------------------------------------- */

struct buf {
    char *p;
    size_t n, cap;
};

void die(const char *fmt, ...) __attribute__((format(printf, 1, 2), noreturn));
/* d may point into b itself (a part of it repeated). */
void put(struct buf *b, const void *d, size_t n);
void puts_(struct buf *b, const char *s);
void putf(struct buf *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
void buf_free(struct buf *b);

/* ---- The daemons (fuzz_http_daemons.c) ------------------------------------------------------ */

struct daemon {
    int index;
    pthread_t thread;
    bool running;
    int port;
    char dir[PATH_MAX];
    char host[32]; /* 127.0.0.1:PORT */
    char *argv[64];
    int argc;
    int rc;
    bool token;
    char model[ID_LEN + 1], scene[ID_LEN + 1], board[ID_LEN + 1];
    char *scene_doc; /* the seed scene, as stored: put back after an input that wrote */
    char etags[6][128];
};

extern struct daemon daemons[NDAEMONS];
extern bool started, verbose, timing;
extern char *skip_list;
extern const char missing_id[];
extern char *fixture_png; /* tests/fixtures/sample/checker.png, also a body's part */
extern size_t fixture_png_n;

int connect_to(const struct daemon *d);
double now_ms(void);
void seed_model(struct daemon *d);
void seed_scene(struct daemon *d);
void seed_board(struct daemon *d);
/* Starts both daemons and seeds their stores; atexit stops them. */
void start(void);

/* ---- Reading answers (fuzz_http_answers.c) -------------------------------------------------- */

/* One connection: what is to be sent, what came back, and the answers parsed so far. */
struct conn {
    int fd;
    struct buf out, in;
    size_t sent, parsed;
    int expect;          /* answers due (-1: unknown, raw bytes) */
    int got;             /* final answers parsed */
    bool head[MAXREQ];   /* request i was HEAD: its answer has no body */
    bool eof, read_done; /* the server closed / we stop reading */
    double last;         /* time of the last progress */
    int status[8];
    char location[4][128]; /* of 201 answers */
    int nlocations;
};

/* A header's value in the header block [p, p+n) (case-insensitive name), copied to out. */
bool header_value(const char *p, size_t n, const char *name, char *out, size_t size);
void exchange(struct conn *cs, int nc, int idle_ms, int limit_ms);
void conn_finish(struct conn *c);
int http(struct daemon *d, const char *method, const char *path, const char *type, const void *body,
         size_t n, int limit_ms, struct buf *answer, char *location, size_t location_size);
/* The id at the end of a Location "/api/models/ID" or "/api/scenes/ID". */
bool id_of(const char *location, char id[ID_LEN + 1]);

/* ---- Reading the input (fuzz_http.c) -------------------------------------------------------- */

struct in {
    const uint8_t *p;
    size_t n;
};

unsigned u8(struct in *in);
unsigned u16(struct in *in);
/* A string of the input: a length byte (at most max), then that many bytes. */
size_t bytes(struct in *in, size_t max, const uint8_t **out);

#define PICK(in, table) ((table)[u8(in) % (sizeof(table) / sizeof((table)[0]))])

/* ---- Building requests (fuzz_http_request.c) ------------------------------------------------ */

extern const struct daemon *cur; /* the daemon of the input being built */
/* Also read by gen_primitive's parameters (fuzz_http_bodies.c); its size is checked against
 * the definition. */
extern const char *const param_values[53];

/* Copies s into b, placeholders replaced. */
void put_subst(struct buf *b, const char *s, size_t n);
void put_input(struct buf *b, struct in *in, size_t max);

struct request {
    struct buf wire;
    bool head, write;
};

void gen_request(struct request *rq, struct in *in);

/* ---- Bodies (fuzz_http_bodies.c) ------------------------------------------------------------ */

void gen_scene(struct buf *b, struct in *in);
void gen_board(struct buf *b, struct in *in);
/* A small OBJ (and now and then an MTL reference), with the input's lines mixed in. */
void gen_obj(struct buf *b, struct in *in);
void gen_gzip(struct buf *b, const char *data, size_t n, bool corrupt);
/* A zip of stored entries (names from the input now and then), maybe with a lying size. */
void gen_zip(struct buf *b, struct in *in);
void gen_multipart(struct buf *b, struct in *in, const char *boundary);

#endif
