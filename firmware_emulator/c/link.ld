/* STM32F429: 2 MB flash at 0x08000000, 192 KB contiguous SRAM (SRAM1+2+3) at 0x20000000.

   Read by GNU ld (arm-none-eabi-gcc) and by LLD (zig cc). zig links with --gc-sections and
   -ffunction-sections, so the runner's entry points (every b2_* function and table, none of
   them referenced from the reset vector) are kept here by name; GNU ld, without
   --gc-sections, keeps every input section anyway. */
ENTRY(b2_reset)

MEMORY
{
    FLASH (rx)  : ORIGIN = 0x08000000, LENGTH = 2048K
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 192K
}

_estack = ORIGIN(RAM) + LENGTH(RAM);
_stack_size = 8K;

SECTIONS
{
    .isr_vector : { KEEP(*(.isr_vector)) } > FLASH
    .text : { KEEP(*(.text.b2_*)) *(.text*) } > FLASH
    .rodata : { . = ALIGN(4); KEEP(*(.rodata.b2_*)) *(.rodata*) } > FLASH
    .ARM.exidx : { *(.ARM.exidx*) } > FLASH
    _sidata = LOADADDR(.data);

    /* The runner's mailbox: config, state, inputs, reference descriptor, outputs. First in
       SRAM, so its address is fixed at 0x20000000. */
    .abi (NOLOAD) : { KEEP(*(.abi)) } > RAM
    .data : { . = ALIGN(4); _sdata = .; KEEP(*(.data.b2_*)) *(.data*) . = ALIGN(4); _edata = .; } > RAM AT > FLASH
    .bss (NOLOAD) : { . = ALIGN(4); _sbss = .; KEEP(*(.bss.b2_*)) *(.bss*) *(COMMON) . = ALIGN(4); _ebss = .; } > RAM

    /* The reference store: the active table's columns (board.REF_STORE_BYTES). */
    .refstore (NOLOAD) : ALIGN(8) { b2_ref_store = .; . += 64K; b2_ref_store_end = .; } > RAM

    ASSERT(b2_ref_store_end <= _estack - _stack_size, "SRAM overflow: no room for the stack")

    /* .comment (not loaded) stays: it names the compiler and linker that made the image. */
}
