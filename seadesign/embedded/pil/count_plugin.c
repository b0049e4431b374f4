/* QEMU TCG plugin: count the guest instructions executed inside a set of address ranges
   (range=START:END, up to 32: the step function and the kernels it calls) and the number of
   entries at entry=ADDR (the step function). Ranges given as shared=START:END (C library
   functions the harness calls too: memcpy under fread) count only between an entry and an
   exit=ADDR (the return address of a call of the step). QEMU 7.2 ships no plugin header here, so
   the few API functions used are declared below (plugin API version 1). Exact and repeatable:
   it counts instructions, not time. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <inttypes.h>
typedef uint64_t qemu_plugin_id_t;
typedef struct qemu_info_t qemu_info_t;
struct qemu_plugin_tb; struct qemu_plugin_insn;
enum qemu_plugin_op { QEMU_PLUGIN_INLINE_ADD_U64 };
typedef void (*qemu_plugin_vcpu_tb_trans_cb_t)(qemu_plugin_id_t id, struct qemu_plugin_tb *tb);
typedef void (*qemu_plugin_udata_cb_t)(qemu_plugin_id_t id, void *userdata);
typedef void (*qemu_plugin_vcpu_udata_cb_t)(unsigned int vcpu_index, void *userdata);
enum qemu_plugin_cb_flags { QEMU_PLUGIN_CB_NO_REGS };
extern void qemu_plugin_register_vcpu_tb_trans_cb(qemu_plugin_id_t id, qemu_plugin_vcpu_tb_trans_cb_t cb);
extern size_t qemu_plugin_tb_n_insns(const struct qemu_plugin_tb *tb);
extern struct qemu_plugin_insn *qemu_plugin_tb_get_insn(const struct qemu_plugin_tb *tb, size_t idx);
extern uint64_t qemu_plugin_insn_vaddr(const struct qemu_plugin_insn *insn);
extern void qemu_plugin_register_vcpu_insn_exec_inline(struct qemu_plugin_insn *insn, enum qemu_plugin_op op, void *ptr, uint64_t imm);
extern void qemu_plugin_register_vcpu_insn_exec_cb(struct qemu_plugin_insn *insn, qemu_plugin_vcpu_udata_cb_t cb, enum qemu_plugin_cb_flags flags, void *userdata);
extern void qemu_plugin_register_atexit_cb(qemu_plugin_id_t id, qemu_plugin_udata_cb_t cb, void *userdata);
extern void qemu_plugin_outs(const char *string);
__attribute__((visibility("default"))) int qemu_plugin_version = 1;
#define MAX_RANGES 32
static uint64_t lo[MAX_RANGES], hi[MAX_RANGES], entry, insns, calls;
static uint64_t exits[MAX_RANGES];
static int n_ranges, n_exits, shared[MAX_RANGES], inside;
/* 0: not counted, 1: counted, 2: counted while inside the step */
static int counted(uint64_t a) {
    int k;
    for (k = 0; k < n_ranges; ++k) { if (a >= lo[k] && a < hi[k]) { return 1 + shared[k]; } }
    return 0;
}
static int is_exit(uint64_t a) {
    int k;
    for (k = 0; k < n_exits; ++k) { if (a == exits[k]) { return 1; } }
    return 0;
}
static void enter(unsigned int vcpu, void *u) { (void)vcpu; (void)u; inside = 1; }
static void leave(unsigned int vcpu, void *u) { (void)vcpu; (void)u; inside = 0; }
static void count_inside(unsigned int vcpu, void *u) { (void)vcpu; (void)u; insns += inside; }
static void tb_trans(qemu_plugin_id_t id, struct qemu_plugin_tb *tb) {
    size_t i, n = qemu_plugin_tb_n_insns(tb);
    (void)id;
    for (i = 0; i < n; ++i) {
        struct qemu_plugin_insn *in = qemu_plugin_tb_get_insn(tb, i);
        uint64_t a = qemu_plugin_insn_vaddr(in);
        int c = counted(a);
        if (c == 1) {
            qemu_plugin_register_vcpu_insn_exec_inline(in, QEMU_PLUGIN_INLINE_ADD_U64, &insns, 1);
        }
        if (c == 2) { qemu_plugin_register_vcpu_insn_exec_cb(in, count_inside, QEMU_PLUGIN_CB_NO_REGS, NULL); }
        if (a == entry) {
            qemu_plugin_register_vcpu_insn_exec_inline(in, QEMU_PLUGIN_INLINE_ADD_U64, &calls, 1);
            qemu_plugin_register_vcpu_insn_exec_cb(in, enter, QEMU_PLUGIN_CB_NO_REGS, NULL);
        }
        if (is_exit(a)) { qemu_plugin_register_vcpu_insn_exec_cb(in, leave, QEMU_PLUGIN_CB_NO_REGS, NULL); }
    }
}
static void at_exit(qemu_plugin_id_t id, void *u) {
    char buf[128]; (void)id; (void)u;
    snprintf(buf, sizeof buf, "insns=%" PRIu64 " calls=%" PRIu64 "\n", insns, calls);
    qemu_plugin_outs(buf);
}
__attribute__((visibility("default")))
int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info, int argc, char **argv) {
    int i; (void)info;
    for (i = 0; i < argc; ++i) {
        if (strncmp(argv[i], "entry=", 6) == 0) { entry = strtoull(argv[i] + 6, NULL, 0); }
        if (strncmp(argv[i], "exit=", 5) == 0) {
            if (n_exits == MAX_RANGES) { return 1; }
            exits[n_exits++] = strtoull(argv[i] + 5, NULL, 0);
        }
        if (strncmp(argv[i], "range=", 6) == 0 || strncmp(argv[i], "shared=", 7) == 0) {
            char *sep;
            int skip = argv[i][0] == 'r' ? 6 : 7;
            if (n_ranges == MAX_RANGES) { return 1; } /* refuse rather than undercount */
            shared[n_ranges] = skip == 7;
            lo[n_ranges] = strtoull(argv[i] + skip, &sep, 0);
            if (*sep != ':') { return 1; }
            hi[n_ranges] = strtoull(sep + 1, NULL, 0);
            ++n_ranges;
        }
    }
    qemu_plugin_register_vcpu_tb_trans_cb(id, tb_trans);
    qemu_plugin_register_atexit_cb(id, at_exit, NULL);
    return 0;
}
