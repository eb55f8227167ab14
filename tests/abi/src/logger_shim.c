/* The FMI logger is variadic; Rust cannot define a variadic function on stable, so this
 * shim formats the message and hands it to a plain callback stored in the environment. */
#include <stdarg.h>
#include <stdio.h>

typedef void (*abi_sink_fn)(void *ctx, int status, const char *category, const char *message);

struct abi_sink {
    abi_sink_fn fn;
    void *ctx;
};

void abi_logger(void *env, const char *instance, int status, const char *category, const char *format, ...) {
    (void)instance;
    char buffer[4096];
    va_list args;
    va_start(args, format);
    vsnprintf(buffer, sizeof buffer, format ? format : "(null)", args);
    va_end(args);
    struct abi_sink *sink = (struct abi_sink *)env;
    if (sink && sink->fn) sink->fn(sink->ctx, status, category ? category : "", buffer);
}
