// stack_private.wgsl — the traversal stack as a per-invocation private
// array (one per invocation, dynamically indexed). Used where the adapter's
// workgroup memory cannot hold `stack_workgroup.wgsl`'s stacks.
// Entries are written at `sp < KD_STACK_SLOTS` only (guarded by the caller).

var<private> kd_stack: array<StackEntry, KD_STACK_SLOTS>;

fn stack_init(lane: u32) {}

fn stack_store(sp: u32, e: StackEntry) {
    kd_stack[sp] = e;
}

fn stack_load(sp: u32) -> StackEntry {
    return kd_stack[sp];
}
