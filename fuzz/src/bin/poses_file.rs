fn main() {
    afl::fuzz!(|data: &[u8]| flashplan_fuzz::poses_file(data));
}
