//! The look that every underfoot chart shares: lines named in a legend, and
//! the legend's box.

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

/// A chart on f64 axes, as every underfoot figure draws.
pub type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// What plotters says when drawing on `DB` fails.
pub type DrawError<DB> = DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>;

/// Draws `points` (in the chart's units) as a line 2 pixels wide in
/// `colour`, named `name` in the legend by a short stroke of the same line.
pub fn named_line<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    name: &str,
    colour: RGBColor,
    points: impl IntoIterator<Item = (f64, f64)>,
) -> Result<(), DrawError<DB>> {
    chart
        .draw_series(LineSeries::new(points, colour.stroke_width(2)))?
        .label(name)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
    Ok(())
}

/// The legend of the series named so far: on white at 80 %, a black border,
/// 12-pixel sans-serif labels.
pub fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
) -> Result<(), DrawError<DB>> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .draw()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A named line and its legend land on the image: the line's colour,
    /// 2 pixels wide where it runs, and the legend's black border.
    #[test]
    fn a_named_line_and_its_legend_are_drawn() {
        // The legend lays out its label: without a font plotters refuses.
        let font = crate::register_font();
        let why = font.as_ref().err().map(ToString::to_string);
        let Some(_) = underfoot_external::needs!()
            .that(font.is_ok(), why.unwrap_or_default())
            .check()
        else {
            return;
        };
        let (w, h) = (200u32, 100u32);
        let mut pixels = vec![255u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut pixels, (w, h)).into_drawing_area();
            let mut chart = ChartBuilder::on(&root)
                .build_cartesian_2d(0.0..1.0, 0.0..1.0)
                .unwrap();
            named_line(&mut chart, "a", RED, [(0.0, 0.5), (1.0, 0.5)]).unwrap();
            legend(&mut chart).unwrap();
            root.present().unwrap();
        }
        let at = |x: u32, y: u32| {
            let i = ((y * w + x) * 3) as usize;
            [pixels[i], pixels[i + 1], pixels[i + 2]]
        };
        // The line runs across the middle, 2 pixels wide.
        let red_rows = (0..h).filter(|&y| at(20, y) == [255, 0, 0]).count();
        assert!((1..=3).contains(&red_rows), "{red_rows} red rows");
        let black = (0..w * h)
            .filter(|&p| at(p % w, p / w) == [0, 0, 0])
            .count();
        assert!(black > 0, "no legend border drawn");
    }
}
