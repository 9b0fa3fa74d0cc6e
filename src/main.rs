//! partloc command line.
fn main() {
    println!("partloc");
}
