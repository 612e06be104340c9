/*
 * Cortex-M4 / GCC integer semantics: the one header that does arithmetic tricks.
 *
 * Mirrors firmware_emulator/core/fixedpoint.py function by function (same names with a b2_
 * prefix). Built with -fwrapv, so signed +, -, * wrap; GCC defines >> on a negative int as
 * an arithmetic shift and int64 -> int32 conversion as modulo 2^32. Where the Python names
 * an instruction (QADD, QSUB, SSAT, USAT, SDIV, SMMUL, SMMULR) the instruction itself is
 * emitted (ACLE intrinsics or one line of inline assembly), so the tests compare the Python
 * model against what the core actually executes.
 */
#ifndef B2_FIXEDPOINT_H
#define B2_FIXEDPOINT_H

#include <arm_acle.h>
#include <stdbool.h>
#include <stdint.h>

#define B2_INLINE static inline __attribute__((always_inline))

B2_INLINE int32_t b2_add32(int32_t a, int32_t b) { return (int32_t)((uint32_t)a + (uint32_t)b); }
B2_INLINE int32_t b2_sub32(int32_t a, int32_t b) { return (int32_t)((uint32_t)a - (uint32_t)b); }
B2_INLINE int32_t b2_mul32(int32_t a, int32_t b) { return (int32_t)((uint32_t)a * (uint32_t)b); }
B2_INLINE int64_t b2_add64(int64_t a, int64_t b) { return (int64_t)((uint64_t)a + (uint64_t)b); }
B2_INLINE int64_t b2_sub64(int64_t a, int64_t b) { return (int64_t)((uint64_t)a - (uint64_t)b); }

/* ASR: floor(x / 2^n). */
B2_INLINE int32_t b2_asr(int32_t x, uint32_t n) { return x >> n; }
B2_INLINE int64_t b2_asr64(int64_t x, uint32_t n) { return x >> n; }
/* LSL on an int32, bits shifted out lost. */
B2_INLINE int32_t b2_lsl32(int32_t x, uint32_t n) { return (int32_t)((uint32_t)x << n); }

/* SDIV: truncates toward zero; INT32_MIN / -1 = INT32_MIN (no trap). Never called with 0. */
B2_INLINE int32_t b2_div_trunc(int32_t a, int32_t b)
{
    int32_t q;
    __asm__("sdiv %0, %1, %2" : "=r"(q) : "r"(a), "r"(b));
    return q;
}
/* C %: a - (a / b) * b (SDIV + MLS), so INT32_MIN % -1 = 0. */
B2_INLINE int32_t b2_mod_trunc(int32_t a, int32_t b) { return b2_sub32(a, b2_mul32(b2_div_trunc(a, b), b)); }
/* int64 / (__aeabi_ldivmod): truncates toward zero; INT64_MIN / -1 wraps (defined here). */
B2_INLINE int64_t b2_div64_trunc(int64_t a, int64_t b)
{
    if (b == -1)
        return (int64_t)(0u - (uint64_t)a);
    return a / b;
}

/* SSAT #n with n a constant: the instruction. */
#define B2_SSAT(x, n) __ssat((x), (n))
#define B2_USAT(x, n) ((int32_t)__usat((x), (n)))
/* Saturation to a run-time width (1..32) of a wide value (compare and select). */
B2_INLINE int64_t b2_ssat_var(int64_t x, uint32_t bits)
{
    int64_t hi = ((int64_t)1 << (bits - 1)) - 1;
    int64_t lo = -((int64_t)1 << (bits - 1));
    return x < lo ? lo : x > hi ? hi : x;
}
B2_INLINE int64_t b2_usat_var(int64_t x, uint32_t bits)
{
    int64_t hi = ((int64_t)1 << bits) - 1;
    return x < 0 ? 0 : x > hi ? hi : x;
}
/* SSAT #32 of an exact 64-bit value. */
B2_INLINE int32_t b2_sat32(int64_t x)
{
    return x < INT32_MIN ? INT32_MIN : x > INT32_MAX ? INT32_MAX : (int32_t)x;
}

/* QADD / QSUB: saturating int32 sum and difference (the instructions). */
B2_INLINE int32_t b2_qadd(int32_t a, int32_t b) { return __qadd(a, b); }
B2_INLINE int32_t b2_qsub(int32_t a, int32_t b) { return __qsub(a, b); }
/* QSUB(0, x): -INT32_MIN gives INT32_MAX. */
B2_INLINE int32_t b2_qneg(int32_t x) { return __qsub(0, x); }

/* x < lo ? lo : x > hi ? hi : x (lo <= hi by contract). */
B2_INLINE int32_t b2_clamp(int32_t x, int32_t lo, int32_t hi) { return x < lo ? lo : x > hi ? hi : x; }
B2_INLINE int64_t b2_clamp64(int64_t x, int64_t lo, int64_t hi) { return x < lo ? lo : x > hi ? hi : x; }
B2_INLINE int32_t b2_iabs_sat(int32_t x) { return x == INT32_MIN ? INT32_MAX : (x >= 0 ? x : -x); }

/* A Q16.16 angle reduced to [-pi, pi]: x % 2pi, then one turn off when beyond pi. */
#define B2_PI_Q16 205887
#define B2_TWO_PI_Q16 411775
B2_INLINE int32_t b2_wrap_pi_q16(int32_t x)
{
    int32_t r = b2_mod_trunc(x, B2_TWO_PI_Q16);
    return r > B2_PI_Q16 ? r - B2_TWO_PI_Q16 : r < -B2_PI_Q16 ? r + B2_TWO_PI_Q16 : r;
}

/* SMULL: exact 64-bit product. */
B2_INLINE int64_t b2_smull(int32_t a, int32_t b) { return (int64_t)a * b; }
/* SMMUL: floor(a*b / 2^32). */
B2_INLINE int32_t b2_smmul(int32_t a, int32_t b)
{
    int32_t r;
    __asm__("smmul %0, %1, %2" : "=r"(r) : "r"(a), "r"(b));
    return r;
}
/* SMMULR: high word of a*b + 0x80000000 (round half up). */
B2_INLINE int32_t b2_smmulr(int32_t a, int32_t b)
{
    int32_t r;
    __asm__("smmulr %0, %1, %2" : "=r"(r) : "r"(a), "r"(b));
    return r;
}
/* Q16.16 multiply: SMULL, ASR 16 (floor), keep the low word (wraps). */
B2_INLINE int32_t b2_mul_q16(int32_t a, int32_t b) { return (int32_t)(b2_smull(a, b) >> 16); }
/* Q16.16 multiply, floor, SSAT 32 of the 64-bit result. */
B2_INLINE int32_t b2_mul_q16_sat(int32_t a, int32_t b) { return b2_sat32(b2_smull(a, b) >> 16); }
/* Q16.16 multiply rounding half up, saturated (|a*b| <= 2^62, so + 0x8000 cannot overflow). */
B2_INLINE int32_t b2_mul_q16_round_sat(int32_t a, int32_t b)
{
    return b2_sat32((b2_smull(a, b) + 0x8000) >> 16);
}
/* SMULL then 64-bit ASR #n (floor). */
B2_INLINE int64_t b2_smull_asr(int32_t a, int32_t b, uint32_t n) { return b2_smull(a, b) >> n; }
/*
 * SMULL, round half up, ASR #n (1..63): floor((p + 2^(n-1)) / 2^n) written as
 * (p >> n) + bit (n-1) of p, which is the same integer without the 64-bit addition, so it is
 * exact even for p = 2^62, n = 63 (where ADDS/ADC of 2^62 would wrap). Python's
 * smull_asr_round is exact there too.
 */
B2_INLINE int64_t b2_smull_asr_round(int32_t a, int32_t b, uint32_t n)
{
    int64_t p = b2_smull(a, b);
    return (p >> n) + ((p >> (n - 1)) & 1);
}
/* Change fractional bits: ASR when dropping, saturating LSL when adding. */
B2_INLINE int32_t b2_requantize(int32_t x, uint32_t from_bits, uint32_t to_bits)
{
    if (from_bits >= to_bits)
        return x >> (from_bits - to_bits);
    return b2_sat32((int64_t)x * ((int64_t)1 << (to_bits - from_bits)));
}

#endif /* B2_FIXEDPOINT_H */
