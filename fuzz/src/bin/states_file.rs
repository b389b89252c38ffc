fn main() {
    afl::fuzz!(|data: &[u8]| flashplan_fuzz::states_file(data));
}
