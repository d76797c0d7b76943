// stack_workgroup.wgsl — the traversal stacks of a whole workgroup in
// workgroup memory, entry `sp` of invocation `lane` at `sp·WG_SIZE + lane`
// (neighbouring lanes at neighbouring addresses). On llvmpipe a private
// array indexed per lane is far slower than this (see `StackKind` in
// src/gpu/shader.rs for the figures). No barriers are needed: every
// invocation only touches its own entries.

const WG_SIZE: u32 = WORKGROUP_X * WORKGROUP_Y;

var<workgroup> kd_stack: array<StackEntry, KD_STACK_SLOTS * WG_SIZE>;
var<private> stack_lane: u32;

fn stack_init(lane: u32) {
    stack_lane = lane;
}

fn stack_store(sp: u32, e: StackEntry) {
    kd_stack[sp * WG_SIZE + stack_lane] = e;
}

fn stack_load(sp: u32) -> StackEntry {
    return kd_stack[sp * WG_SIZE + stack_lane];
}
