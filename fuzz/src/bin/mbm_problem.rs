fn main() {
    afl::fuzz!(|data: &[u8]| flashplan_fuzz::mbm_problem(data));
}
