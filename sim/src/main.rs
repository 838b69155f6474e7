fn main() {
    eprintln!("animatron-sim: the emulators have not landed yet (issue 3)");
    std::process::exit(2);
}
