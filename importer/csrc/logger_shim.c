/* The FMI 2.0 logger callback is C-variadic:
 *
 *   void logger(fmi2ComponentEnvironment env, fmi2String instanceName, fmi2Status status,
 *               fmi2String category, fmi2String message, ...);
 *
 * `message` is a printf format. This shim formats it with vsnprintf and hands the finished
 * text to a Rust function whose pointer is the first field of the environment struct the
 * importer passes as componentEnvironment. No Rust symbol is referenced from C.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

typedef void (*fmi_importer_log_sink)(void *env, const char *instance, int status,
                                 const char *category, const char *text);

/* Layout shared with Rust (`#[repr(C)] struct LogEnv`, first field). */
typedef struct {
    fmi_importer_log_sink sink;
} fmi_importer_log_env;

#define FMI_IMPORTER_LOG_STACK 1024
/* Longer messages are truncated to this many bytes. */
#define FMI_IMPORTER_LOG_MAX (64 * 1024)

void fmi_importer_fmi2_logger(void *env, const char *instance, int status, const char *category,
                         const char *message, ...) {
    char stack_buf[FMI_IMPORTER_LOG_STACK];
    char *text = stack_buf;
    char *heap = NULL;
    if (message == NULL) {
        stack_buf[0] = '\0';
    } else {
        va_list ap;
        va_list ap2;
        va_start(ap, message);
        va_copy(ap2, ap);
        int n = vsnprintf(stack_buf, sizeof stack_buf, message, ap);
        va_end(ap);
        if (n < 0) {
            snprintf(stack_buf, sizeof stack_buf, "(unformattable log message)");
        } else if ((size_t)n >= sizeof stack_buf) {
            size_t len = (size_t)n < FMI_IMPORTER_LOG_MAX ? (size_t)n + 1 : FMI_IMPORTER_LOG_MAX;
            heap = (char *)malloc(len);
            if (heap != NULL) {
                vsnprintf(heap, len, message, ap2);
                text = heap;
            }
        }
        va_end(ap2);
    }
    fmi_importer_log_env *e = (fmi_importer_log_env *)env;
    if (e != NULL && e->sink != NULL) {
        e->sink(env, instance, status, category, text);
    } else {
        fprintf(stderr, "[fmu %s] %s\n", instance ? instance : "?", text);
    }
    free(heap);
}
