/* Bare-metal start-up for the C firmware on a Cortex-M4F: the vector table,
 * .data/.bss set-up, the FPU switched on (the Rust library is built for the
 * hard-float ABI), and ARM semihosting for output and exit. No C library. */
#include <stddef.h>
#include <stdint.h>

extern uint32_t __data_start, __data_end, __data_load, __bss_start, __bss_end, __stack_top;
int main(void);

/* Semihosting: r0 = operation, r1 = argument, `bkpt 0xab`. */
static uintptr_t semihost(uintptr_t op, const void *arg) {
    register uintptr_t r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

/* Writes to the host's standard output: SYS_OPEN ":tt" for writing (mode 4)
 * once, then SYS_WRITE (SYS_WRITE0 goes to QEMU's standard error). */
void semihost_write(const char *s) {
    static uintptr_t handle = (uintptr_t)-1;
    if (handle == (uintptr_t)-1) {
        const uintptr_t open_args[3] = {(uintptr_t)":tt", 4, 3};
        handle = semihost(0x01, open_args);
    }
    size_t n = 0;
    while (s[n]) n++;
    const uintptr_t write_args[3] = {handle, (uintptr_t)s, n};
    semihost(0x05, write_args);
}

_Noreturn void semihost_exit(int ok) {
    /* SYS_EXIT: ADP_Stopped_ApplicationExit (QEMU exits 0), else RunTimeErrorUnknown (1). */
    semihost(0x18, (const void *)(uintptr_t)(ok ? 0x20026 : 0x20023));
    for (;;) {}
}

_Noreturn void reset_handler(void) {
    uint32_t *src = &__data_load, *dst = &__data_start;
    while (dst < &__data_end) *dst++ = *src++;
    for (dst = &__bss_start; dst < &__bss_end; ) *dst++ = 0;
    /* CPACR: full access to CP10 and CP11 (the FPU). */
    *(volatile uint32_t *)0xE000ED88 |= 0xFu << 20;
    __asm__ volatile("dsb\n isb" ::: "memory");
    semihost_exit(main() == 0);
}

_Noreturn static void fault_handler(void) {
    semihost_write("fault\n");
    semihost_exit(0);
}

__attribute__((section(".vectors"), used)) static const void *const vectors[16] = {
    &__stack_top, (const void *)reset_handler, (const void *)fault_handler, (const void *)fault_handler,
    (const void *)fault_handler, (const void *)fault_handler, (const void *)fault_handler,
};
