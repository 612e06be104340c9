/*
 * Minimal Cortex-M4 startup for the emulated STM32F429: vector table, reset (copy .data,
 * zero .bss), the halt address the runner returns to, and the memcpy/memset GCC may call for
 * struct copies (-ffreestanding still allows it to).
 *
 * A real startup would also enable CP10/CP11 in SCB->CPACR; the control core never touches
 * the FPU, so this one leaves it off (on the part a VFP instruction would then raise a NOCP
 * UsageFault). Unicorn does not enforce CPACR, so the proof of "no float" is the build's
 * disassembly check (firmware_emulator/arm/build.py), not a fault at run time.
 */
#include <stddef.h>
#include <stdint.h>

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;

void b2_reset(void);
void b2_halt(void);
void b2_fault(void);

__attribute__((section(".isr_vector"), used)) void (*const b2_vectors[16])(void) = {
    (void (*)(void))(&_estack), b2_reset, b2_fault, b2_fault, b2_fault, b2_fault, b2_fault,
    0, 0, 0, 0, b2_fault, b2_fault, 0, b2_fault, b2_fault,
};

void b2_reset(void)
{
    volatile uint32_t *src = &_sidata, *dst = &_sdata;
    while (dst < &_edata)
        *dst++ = *src++;
    for (dst = &_sbss; dst < &_ebss;)
        *dst++ = 0;
}

/* The runner sets LR to this address: a call has returned when the PC gets here. */
__attribute__((noinline, used)) void b2_halt(void)
{
    for (;;)
        __asm__ volatile("nop");
}

/* Every fault vector: the runner reports a PC stuck here as a fault. */
__attribute__((noinline, used)) void b2_fault(void)
{
    for (;;)
        __asm__ volatile("nop");
}

void *memcpy(void *restrict d, const void *restrict s, size_t n)
{
    unsigned char *dp = d;
    const unsigned char *sp = s;
    while (n--)
        *dp++ = *sp++;
    return d;
}

void *memset(void *d, int c, size_t n)
{
    unsigned char *dp = d;
    while (n--)
        *dp++ = (unsigned char)c;
    return d;
}
