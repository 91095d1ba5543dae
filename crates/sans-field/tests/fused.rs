//! `Field::value_and_gradient` is bit for bit `Field::value` and `Field::gradient`: the
//! engine uses one or the other depending on the swarm's size, and results must not
//! change with it.

use sans_field::Field;

#[test]
fn one_pass_gives_the_same_bits_as_two() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fields");
    for name in ["complex.toml", "single_source.toml", "single_sink.toml", "testbed_sink.toml", "hill_grid.toml"] {
        let field = Field::load(format!("{root}/{name}").as_ref()).expect("a shipped field");
        let d = *field.domain();
        for i in 0..=40 {
            for j in 0..=40 {
                // Inside the domain and a little beyond it.
                let p = [
                    d.xmin - 10.0 + (d.width() + 20.0) * f64::from(i) / 40.0,
                    d.ymin - 10.0 + (d.height() + 20.0) * f64::from(j) / 40.0 + 1e-3 * f64::from(i),
                ];
                let (v, g) = field.value_and_gradient(p);
                assert_eq!(v.to_bits(), field.value(p).to_bits(), "{name} value at {p:?}");
                let g2 = field.gradient(p);
                assert_eq!((g[0].to_bits(), g[1].to_bits()), (g2[0].to_bits(), g2[1].to_bits()), "{name} at {p:?}");
            }
        }
    }
}
