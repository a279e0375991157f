//! One entry to the LP solvers: [`LpProblem::solve`] takes an
//! [`LpRequest`] (the solver, the certificate width, where the fast path
//! starts) and answers with an [`LpAnswer`] (the solution, who answered,
//! an optimal basis when one was wanted, the interior point's last
//! iterate). Every design LP, m* LP, constraint-generation round and
//! second-stage LP is solved through it; the methods it chooses among
//! ([`LpProblem::solve_to`], [`LpProblem::solve_fast_screened`],
//! [`LpProblem::solve_from_basis`], ...) are its building blocks.

use super::cancel::cancelled;
use super::ipm::IpmState;
use super::{LpProblem, LpSolution, SolveStatus};

/// Which LP solver a design uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Solver {
    /// clarabel (interior point, sparse), certified and polished: the
    /// reference.
    Clarabel,
    /// The dense interior-point method on the normal equations
    /// ([`LpProblem::solve_fast`]), certified and polished the same way;
    /// clarabel on anything but a clean certified optimum. The default, as
    /// on the command line.
    #[default]
    Fast,
}

/// Who answered a design's LP.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SolvedBy {
    #[default]
    Clarabel,
    Fast,
    /// The fast path gave no certified optimum and clarabel answered.
    Fallback,
    /// The simplex method from a neighbouring design's optimal basis.
    Warm,
}

/// How the fast solver starts on a design (clarabel ignores it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WarmStart<'a> {
    /// Cold, and no basis wanted.
    #[default]
    Off,
    /// Cold, and the optimal basis wanted for the design's neighbours.
    Root,
    /// From this optimal basis of a neighbouring design of the same LP
    /// shape ([`LpProblem::solve_from_basis`]); cold (as `Root`) when that
    /// fails.
    From(&'a [usize]),
    /// From the first of these optimal bases (neighbouring designs of the
    /// same LP shape, in the order given) from which the simplex method
    /// reaches a certified optimum within its pivot budget; cold (as
    /// `Root`) when none does. With peak bounds, from the first only.
    FromFirst(&'a [Vec<usize>]),
}

/// Where the fast path starts an LP (clarabel always starts cold).
#[derive(Debug, Clone)]
pub enum LpStart<'a> {
    /// A design's LP: the simplex method from `WarmStart`'s basis, else the
    /// screened interior point, else clarabel; an optimal basis for the
    /// neighbours unless `Off`.
    Warm(WarmStart<'a>),
    /// A constraint-generation round of a wide LP (gamma_limit's m*): the
    /// interior point from this iterate (cold without one), else clarabel;
    /// the answer carries the last iterate for the next round.
    Iterate(Option<IpmState>),
    /// A second-stage LP (docs/conventions.md §13), whose thin interior
    /// stalls the interior point: the simplex method within `pivots` from
    /// `basis`, else from the basis the point (x, z) near an optimum
    /// picks, else clarabel with its polished vertex's basis.
    Simplex {
        basis: Option<&'a [usize]>,
        point: Option<(&'a [f64], &'a [f64])>,
        pivots: usize,
    },
    /// An answer certified by its own duals, for a dual lower bound
    /// ([`LpProblem::solve_bound`], clarabel's, whatever the solver).
    DualBound,
}

/// One LP to solve: by which solver, to which certificate width
/// (relative, [`super::certificate_width`]), from where.
#[derive(Debug, Clone)]
pub struct LpRequest<'a> {
    pub solver: Solver,
    pub certified: f64,
    pub start: LpStart<'a>,
}

impl<'a> LpRequest<'a> {
    /// A design's LP from `warm` ([`LpStart::Warm`]).
    pub fn warm(solver: Solver, certified: f64, warm: WarmStart<'a>) -> Self {
        Self {
            solver,
            certified,
            start: LpStart::Warm(warm),
        }
    }
}

/// One LP's answer: the solution, who answered, an optimal basis when one
/// was wanted and found, and (for [`LpStart::Iterate`]) the interior
/// point's last iterate.
#[derive(Debug, Clone)]
pub struct LpAnswer {
    pub solution: LpSolution,
    pub solved_by: SolvedBy,
    pub basis: Option<Vec<usize>>,
    pub iterate: Option<IpmState>,
}

impl LpAnswer {
    fn new(solution: LpSolution, solved_by: SolvedBy, basis: Option<Vec<usize>>) -> Self {
        Self {
            solution,
            solved_by,
            basis,
            iterate: None,
        }
    }
}

impl LpProblem {
    /// Solves the LP as `req` asks ([`LpStart`] says how each start is
    /// answered); never fails: a solver's trouble is the solution's status.
    pub fn solve(&self, req: LpRequest<'_>) -> LpAnswer {
        let LpRequest {
            solver,
            certified,
            start,
        } = req;
        if let LpStart::DualBound = start {
            return LpAnswer::new(self.solve_bound(certified), SolvedBy::Clarabel, None);
        }
        if solver == Solver::Clarabel {
            return LpAnswer::new(self.solve_to(certified), SolvedBy::Clarabel, None);
        }
        match start {
            LpStart::Warm(warm) => {
                let from = match warm {
                    WarmStart::From(basis) => self.solve_from_basis(basis, certified),
                    WarmStart::FromFirst(bases) => bases
                        .iter()
                        .find_map(|b| self.solve_from_basis(b, certified)),
                    _ => None,
                };
                if let Some((sol, basis)) = from {
                    return LpAnswer::new(sol, SolvedBy::Warm, Some(basis));
                }
                let (sol, by) = self.or_fallback(self.solve_fast_screened(certified), certified);
                let basis = (warm != WarmStart::Off && sol.status == SolveStatus::Solved)
                    .then(|| self.basis_of(&sol))
                    .flatten();
                LpAnswer::new(sol, by, basis)
            }
            LpStart::Iterate(from) => {
                let (sol, last) = self.solve_fast_from(certified, from);
                let (sol, by) = self.or_fallback(sol, certified);
                LpAnswer {
                    iterate: last,
                    ..LpAnswer::new(sol, by, None)
                }
            }
            LpStart::Simplex {
                basis,
                point,
                pivots,
            } => {
                let warm = basis
                    .and_then(|b| self.solve_from_basis_within(b, certified, pivots))
                    .or_else(|| {
                        point.and_then(|(x, z)| self.solve_from_point(x, z, certified, pivots))
                    });
                if let Some((sol, b)) = warm {
                    return LpAnswer::new(sol, SolvedBy::Warm, Some(b));
                }
                let sol = self.solve_to(certified);
                let basis = (sol.status == SolveStatus::Solved)
                    .then(|| self.basis_of(&sol))
                    .flatten();
                LpAnswer::new(sol, SolvedBy::Fallback, basis)
            }
            LpStart::DualBound => unreachable!("answered above"),
        }
    }

    /// The fast path's answer, or clarabel's when the fast path gave none
    /// (and no cancellation stopped it, [`super::cancel::with_cancel`]).
    fn or_fallback(&self, fast: Option<LpSolution>, certified: f64) -> (LpSolution, SolvedBy) {
        match fast {
            Some(sol) => (sol, SolvedBy::Fast),
            None if cancelled() => (LpSolution::unsolved(SolveStatus::Numerical), SolvedBy::Fast),
            None => (self.solve_to(certified), SolvedBy::Fallback),
        }
    }

    /// The optimal basis of a solved answer ([`LpProblem::optimal_basis`]).
    fn basis_of(&self, sol: &LpSolution) -> Option<Vec<usize>> {
        let mut x = sol.q.clone();
        x.extend(sol.gamma);
        self.optimal_basis(&x, &sol.duals)
    }
}
