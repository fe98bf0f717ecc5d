//! The profile bound's classifier: a driver's cluster predicted from its questionnaire
//! answers alone, leave-one-driver-out. The answers are encoded as numbers (integer and
//! Likert answers as they are, single choices one-hot, multiple choices multi-hot; free text,
//! a choice column with more distinct answers than half the drivers, is left out), each
//! column standardized on the training drivers of the fold, and a multinomial logistic
//! regression (L2 penalty 1/n on the mean cross-entropy, as scikit-learn's C = 1) is fitted
//! by full-batch gradient descent from zero: deterministic.

use crate::dataset::tables::{AnswerColumn, Answers};
use ndarray::{Array1, Array2, Axis};
use std::collections::{BTreeMap, BTreeSet};

/// Gradient-descent steps and step size of the fit.
const STEPS: usize = 1500;
const STEP_SIZE: f64 = 0.5;

/// The answers of `drivers` (rows in that order) as a numeric matrix, NaN where unanswered,
/// and the column names (`question` or `question=option`).
pub fn encode(answers: &Answers, drivers: &[String]) -> (Array2<f64>, Vec<String>) {
    let row_of: BTreeMap<&str, usize> = answers.drivers.iter().enumerate().map(|(i, d)| (d.as_str(), i)).collect();
    let rows: Vec<Option<usize>> = drivers.iter().map(|d| row_of.get(d.as_str()).copied()).collect();
    let mut cols: Vec<(String, Vec<f64>)> = Vec::new();
    for (name, column) in &answers.columns {
        match column {
            AnswerColumn::Number(v) => cols.push((name.clone(), rows.iter().map(|r| r.and_then(|r| v[r]).unwrap_or(f64::NAN)).collect())),
            AnswerColumn::Choice(v) => {
                let picked: Vec<Option<&String>> = rows.iter().map(|r| r.and_then(|r| v[r].as_ref())).collect();
                let levels: BTreeSet<&String> = picked.iter().flatten().copied().collect();
                if levels.len() * 2 > drivers.len() {
                    continue; // free text
                }
                for l in levels {
                    let values = picked.iter().map(|p| p.map_or(f64::NAN, |p| f64::from(u8::from(p == l)))).collect();
                    cols.push((format!("{name}={l}"), values));
                }
            }
            AnswerColumn::Choices(v) => {
                let picked: Vec<Option<&Vec<String>>> = rows.iter().map(|r| r.and_then(|r| v[r].as_ref())).collect();
                let levels: BTreeSet<&String> = picked.iter().flatten().flat_map(|p| p.iter()).collect();
                for l in levels {
                    let values = picked.iter().map(|p| p.map_or(f64::NAN, |p| f64::from(u8::from(p.contains(l))))).collect();
                    cols.push((format!("{name}={l}"), values));
                }
            }
        }
    }
    let x = Array2::from_shape_fn((drivers.len(), cols.len()), |(i, j)| cols[j].1[i]);
    (x, cols.into_iter().map(|c| c.0).collect())
}

/// Standardizes the columns of `x` with the mean and std of the rows `fit` (a missing value
/// becomes 0; a column constant on them is dropped, i.e. set to 0).
fn standardize(x: &Array2<f64>, fit: &[usize]) -> Array2<f64> {
    let mut out = Array2::zeros(x.raw_dim());
    for j in 0..x.ncols() {
        let v: Vec<f64> = fit.iter().map(|&i| x[[i, j]]).filter(|v| v.is_finite()).collect();
        if v.is_empty() {
            continue;
        }
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let sd = (v.iter().map(|a| (a - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt();
        if sd < 1e-12 {
            continue;
        }
        for i in 0..x.nrows() {
            out[[i, j]] = if x[[i, j]].is_finite() { (x[[i, j]] - m) / sd } else { 0.0 };
        }
    }
    out
}

/// A multinomial logistic regression fitted on rows `x` with labels in `0..k`.
struct Softmax {
    w: Array2<f64>,
    b: Array1<f64>,
}

impl Softmax {
    fn fit(x: &Array2<f64>, y: &[usize], k: usize) -> Softmax {
        let (n, p) = (x.nrows(), x.ncols());
        let lambda = 1.0 / n as f64;
        let mut s = Softmax { w: Array2::zeros((p, k)), b: Array1::zeros(k) };
        for _ in 0..STEPS {
            let mut g = s.probabilities(x);
            for (i, &yi) in y.iter().enumerate() {
                g[[i, yi]] -= 1.0;
            }
            g /= n as f64;
            let gw = x.t().dot(&g) + &s.w * lambda;
            let gb = g.sum_axis(Axis(0));
            s.w -= &(gw * STEP_SIZE);
            s.b -= &(gb * STEP_SIZE);
        }
        s
    }

    fn probabilities(&self, x: &Array2<f64>) -> Array2<f64> {
        let mut z = x.dot(&self.w) + &self.b;
        for mut row in z.rows_mut() {
            let m = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            row.mapv_inplace(|v| (v - m).exp());
            let s = row.sum();
            row /= s;
        }
        z
    }

    /// The most probable class (the lowest on ties).
    fn predict(&self, x: &Array2<f64>) -> Vec<usize> {
        self.probabilities(x)
            .rows()
            .into_iter()
            .map(|r| r.iter().enumerate().fold((0, f64::NEG_INFINITY), |best, (c, &v)| if v > best.1 { (c, v) } else { best }).0)
            .collect()
    }
}

/// Each row's class predicted by a regression fitted on all the other rows.
pub fn leave_one_out(x: &Array2<f64>, labels: &[usize], k: usize) -> Vec<usize> {
    let n = x.nrows();
    (0..n)
        .map(|held| {
            let fit: Vec<usize> = (0..n).filter(|&i| i != held).collect();
            let z = standardize(x, &fit);
            let train = z.select(Axis(0), &fit);
            let y: Vec<usize> = fit.iter().map(|&i| labels[i]).collect();
            Softmax::fit(&train, &y, k).predict(&z.select(Axis(0), &[held]))[0]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    #[test]
    fn encoding_one_hots_choices_and_drops_free_text() {
        let answers = Answers {
            drivers: vec!["D01".into(), "D02".into(), "D03".into(), "D04".into()],
            columns: vec![
                ("age".into(), AnswerColumn::Number(vec![Some(30.0), None, Some(50.0), Some(20.0)])),
                ("word".into(), AnswerColumn::Choice(vec![Some("calm".into()), Some("fast".into()), Some("calm".into()), None])),
                ("job".into(), AnswerColumn::Choice(vec![Some("a".into()), Some("b".into()), Some("c".into()), Some("d".into())])),
                (
                    "roads".into(),
                    AnswerColumn::Choices(vec![Some(vec!["city".into(), "highway".into()]), Some(vec![]), None, Some(vec!["city".into()])]),
                ),
            ],
        };
        let drivers: Vec<String> = ["D03", "D01", "D09"].iter().map(|s| s.to_string()).collect();
        let (x, names) = encode(&answers, &drivers);
        assert_eq!(names, ["age", "word=calm", "roads=city", "roads=highway"]);
        assert_eq!(x.row(0).to_vec()[..2], [50.0, 1.0]);
        assert!(x[[0, 2]].is_nan(), "D03 left the multiple choice unanswered");
        assert_eq!(x.row(1).to_vec(), [30.0, 1.0, 1.0, 1.0]);
        assert!(x.row(2).iter().all(|v| v.is_nan()), "a driver without answers");
    }

    #[test]
    fn leave_one_out_recovers_groups_the_answers_separate() {
        // Three groups told apart by two answers, plus three noise answers.
        let mut rng = Rng::stream(3, &[]);
        let labels: Vec<usize> = (0..24).map(|i| i % 3).collect();
        let x = Array2::from_shape_fn((24, 5), |(i, j)| match j {
            0 => labels[i] as f64 * 2.0 + rng.normal() * 0.5,
            1 => f64::from(u8::from(labels[i] == 2)) + rng.normal() * 0.3,
            _ => rng.normal(),
        });
        let predicted = leave_one_out(&x, &labels, 3);
        let hits = predicted.iter().zip(&labels).filter(|(a, b)| a == b).count();
        assert!(hits >= 21, "{hits} of 24");
        // Answers that carry nothing predict no better than the majority.
        let noise = Array2::from_shape_fn((24, 5), |_| rng.normal());
        let hits = leave_one_out(&noise, &labels, 3).iter().zip(&labels).filter(|(a, b)| a == b).count();
        assert!(hits <= 14, "{hits} of 24 from noise");
    }
}
