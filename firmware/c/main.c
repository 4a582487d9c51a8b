/* The tracker through the C ABI on a Cortex-M4F: a static buffer holds it
 * (lumped_tracker_init, no allocator), the sequence comes from the
 * generated sequence.h (lumped_tools::blob::c_source), and each frame's
 * Lumped Error is printed as the bits of its six doubles, the lines the
 * host twin (lumped-firmware-host --f64) prints for the same blob.
 *
 * Built with -DLUMPED_EMBEDDED against liblumped_ffi.a of feature
 * `embedded`, the tracker computes in f32 with capacity for 256 particles;
 * the doubles printed are then f32 values, widened exactly. */
#include <stddef.h>
#include <stdint.h>
#include "lumped.h"
#include "sequence.h"

void semihost_write(const char *s);

/* Room for the tracker: checked against lumped_tracker_size() at run time. */
#if defined(LUMPED_EMBEDDED)
#define TRACKER_BYTES (32u * 1024u)
#else
#define TRACKER_BYTES (1536u * 1024u)
#endif
static unsigned char tracker_memory[TRACKER_BYTES] __attribute__((aligned(16)));

/* Peak stack by painting: a pattern below main's frame, scanned at the end. */
#define PAINT_WORDS (64u * 1024u)
#define PAINT 0xa5a55a5au
static volatile uint32_t *paint_top;

static void __attribute__((noinline)) paint_stack(void) {
    /* Leave this function's own frame alone: start 256 bytes below it. */
    volatile uint32_t *top = (volatile uint32_t *)__builtin_frame_address(0) - 64;
    for (uint32_t i = 1; i <= PAINT_WORDS; ++i) top[-(int32_t)i] = PAINT;
    paint_top = top;
}

/* SysTick as a free-running 24-bit down-counter on the core clock. Under
 * QEMU with -icount shift=0 its ticks count instructions (calibrated
 * against a loop of known length); on hardware they count cycles. */
#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)

static uint32_t ticks_since(uint32_t start) { return (start - SYST_CVR) & 0x00FFFFFFu; }

/* Exactly three instructions per iteration (nop, subs, bne). */
static void __attribute__((noinline)) count_down(uint32_t n) {
    __asm__ volatile("1: nop\n subs %0, %0, #1\n bne 1b" : "+r"(n));
}

static size_t stack_peak(void) {
    uint32_t i = PAINT_WORDS;
    while (i > 0 && paint_top[-(int32_t)i] == PAINT) --i;
    return (size_t)i * 4u;
}

static char *put_str(char *p, const char *s, const char *end) {
    while (*s && p < end) *p++ = *s++;
    return p;
}

static char *put_hex(char *p, uint64_t x, int digits) {
    for (int i = digits - 1; i >= 0; --i) *p++ = "0123456789abcdef"[(x >> (4 * i)) & 0xf];
    return p;
}

static char *put_dec(char *p, size_t x) {
    char tmp[24];
    int n = 0;
    do { tmp[n++] = (char)('0' + x % 10); x /= 10; } while (x);
    while (n) *p++ = tmp[--n];
    return p;
}

static void fail(const char *what, int status) {
    char line[96], *p = line;
    p = put_str(p, "error: ", line + 80);
    p = put_str(p, what, line + 80);
    *p++ = ' ';
    p = put_dec(p, (size_t)status);
    *p++ = '\n';
    *p = 0;
    semihost_write(line);
}

/* One line: a, x, b, then y and c when c is given. */
static void report(const char *a, size_t x, const char *b, size_t y, const char *c) {
    /* Text stops at `end`, which leaves room for two numbers and "\n". */
    char line[96], *p = line, *end = line + 48;
    p = put_str(p, a, end);
    p = put_dec(p, x);
    p = put_str(p, b, end);
    if (c) {
        p = put_dec(p, y);
        p = put_str(p, c, end);
    }
    *p++ = '\n';
    *p = 0;
    semihost_write(line);
}

int main(void) {
    paint_stack();
    SYST_RVR = 0x00FFFFFFu;
    SYST_CVR = 0;
    SYST_CSR = 5u; /* enabled, core clock, no interrupt */
    uint32_t t0 = SYST_CVR;
    count_down(1000000u);
    report("calibration ", 3000000u, " instructions ", ticks_since(t0), " ticks");
    report("", lumped_tracker_size(), " tracker bytes", 0, 0);
    if (lumped_tracker_size() > sizeof tracker_memory) {
        fail("tracker buffer too small", 0);
        return 1;
    }
    LumpedConfig config;
    int st = lumped_config_default(SEQ_MODE, &config);
    if (st != LUMPED_STATUS_OK) { fail("lumped_config_default", st); return 1; }
    seq_config(&config);
    LumpedTracker *tracker = 0;
    st = lumped_tracker_init(tracker_memory, sizeof tracker_memory, &seq_setup, &config, &tracker);
    if (st != LUMPED_STATUS_OK) { fail("lumped_tracker_init", st); return 1; }
    for (size_t i = 0; i < SEQ_FRAMES; ++i) {
        t0 = SYST_CVR;
        st = lumped_tracker_step(tracker, &seq_frames[i], 0);
        uint32_t ticks = ticks_since(t0);
        if (st != LUMPED_STATUS_OK) { fail("lumped_tracker_step", st); return 1; }
        report("ticks ", ticks, "", 0, 0);
        double lumped[6];
        st = lumped_tracker_lumped_error(tracker, lumped);
        if (st != LUMPED_STATUS_OK) { fail("lumped_tracker_lumped_error", st); return 1; }
        char line[160], *p = line;
        p = put_str(p, "frame ", line + 8);
        p = put_dec(p, i);
        for (int k = 0; k < 6; ++k) {
            uint64_t bits;
            __builtin_memcpy(&bits, &lumped[k], sizeof bits);
            *p++ = ' ';
            p = put_hex(p, bits, 16);
        }
        *p++ = '\n';
        *p = 0;
        semihost_write(line);
    }
    report("stack_peak_bytes ", stack_peak(), "", 0, 0);
    return 0;
}
