/*
 * LD_PRELOAD shim that lets User-Mode Linux boot on hosts with a large XSAVE area.
 *
 * UML restores its guests' FPU state with PTRACE_SETREGSET(NT_X86_XSTATE) and a buffer of the
 * size it was built for (2,696 bytes).  Hosts with AMX have an 11,008-byte xstate and their kernel
 * refuses a shorter buffer (EFAULT), so UML panics at boot with "ptrace set fp regs failed,
 * errno = 14".  For that one request we read the full xstate first, lay UML's bytes over its
 * start (which holds the legacy area and the XSAVE header UML knows about) and write the full
 * buffer back.  Every other call goes to glibc's ptrace unchanged.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <elf.h>
#include <stdarg.h>
#include <string.h>
#include <sys/ptrace.h>
#include <sys/types.h>
#include <sys/uio.h>

#ifndef NT_X86_XSTATE
#define NT_X86_XSTATE 0x202
#endif

typedef long (*ptrace_fn)(int, pid_t, void *, void *);

static __thread unsigned char full_xstate[1 << 16];

long ptrace(enum __ptrace_request request, ...)
{
    va_list ap;
    va_start(ap, request);
    pid_t pid = va_arg(ap, pid_t);
    void *addr = va_arg(ap, void *);
    void *data = va_arg(ap, void *);
    va_end(ap);

    static ptrace_fn real_ptrace;
    if (!real_ptrace)
        real_ptrace = (ptrace_fn)dlsym(RTLD_NEXT, "ptrace");

    if (request == PTRACE_SETREGSET && (unsigned long)addr == NT_X86_XSTATE && data) {
        struct iovec *given = data;
        struct iovec full = {full_xstate, sizeof full_xstate};
        if (real_ptrace(PTRACE_GETREGSET, pid, addr, &full) == 0 && full.iov_len > given->iov_len) {
            memcpy(full_xstate, given->iov_base, given->iov_len);
            return real_ptrace(PTRACE_SETREGSET, pid, addr, &full);
        }
    }
    return real_ptrace((int)request, pid, addr, data);
}
