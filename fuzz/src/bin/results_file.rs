fn main() {
    afl::fuzz!(|data: &[u8]| flashplan_fuzz::results_file(data));
}
