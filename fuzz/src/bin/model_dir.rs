fn main() {
    afl::fuzz!(|data: &[u8]| flashplan_fuzz::model_dir(data));
}
