fn main() {
    afl::fuzz!(|data: &[u8]| flashplan_fuzz::query_file(data));
}
