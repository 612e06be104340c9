/* STM32F429: 2 MB flash at 0x08000000, 192 KB contiguous SRAM (SRAM1+2+3) at 0x20000000. */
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
    .text : { *(.text*) } > FLASH
    .rodata : { . = ALIGN(4); *(.rodata*) } > FLASH
    .ARM.exidx : { *(.ARM.exidx*) } > FLASH
    _sidata = LOADADDR(.data);

    /* The runner's mailbox: config, state, inputs, reference descriptor, outputs. First in
       SRAM, so its address is fixed at 0x20000000. */
    .abi (NOLOAD) : { KEEP(*(.abi)) } > RAM
    .data : { . = ALIGN(4); _sdata = .; *(.data*) . = ALIGN(4); _edata = .; } > RAM AT > FLASH
    .bss (NOLOAD) : { . = ALIGN(4); _sbss = .; *(.bss*) *(COMMON) . = ALIGN(4); _ebss = .; } > RAM

    /* The reference store: the active table's columns (board.REF_STORE_BYTES). */
    .refstore (NOLOAD) : ALIGN(8) { b2_ref_store = .; . += 64K; b2_ref_store_end = .; } > RAM

    ASSERT(b2_ref_store_end <= _estack - _stack_size, "SRAM overflow: no room for the stack")

    /DISCARD/ : { *(.comment) *(.ARM.attributes.discard) }
}
