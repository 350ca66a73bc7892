//! The module paths before the `filter/`, `sensor/`, `strut/` folders still name the same
//! items for one release (CHANGELOG): a program written against 0.2 still compiles and gets
//! the same types.

use core::any::TypeId;

#[test]
fn old_module_paths_name_the_new_items() {
    assert_eq!(
        TypeId::of::<strut_kf::fusion::FusionConfig<f64>>(),
        TypeId::of::<strut_kf::strut::config::FusionConfig<f64>>()
    );
    assert_eq!(
        TypeId::of::<strut_kf::fusion::StrutFusion<f64>>(),
        TypeId::of::<strut_kf::strut::fusion::StrutFusion<f64>>()
    );
    assert_eq!(
        TypeId::of::<strut_kf::kalman::KalmanFilter<f64, 3, 1>>(),
        TypeId::of::<strut_kf::filter::kalman::KalmanFilter<f64, 3, 1>>()
    );
    assert_eq!(
        TypeId::of::<strut_kf::sensors::Encoder<f64>>(),
        TypeId::of::<strut_kf::sensor::quantisers::Encoder<f64>>()
    );
    assert_eq!(
        TypeId::of::<strut_kf::run::Run>(),
        TypeId::of::<strut_kf::strut::run::Run>()
    );
    assert_eq!(
        TypeId::of::<strut_kf::accel::AccelErrorModel<f64>>(),
        TypeId::of::<strut_kf::sensor::accel::AccelErrorModel<f64>>()
    );
    assert_eq!(
        TypeId::of::<strut_kf::bank::FilterBank<f64, 3>>(),
        TypeId::of::<strut_kf::filter::bank::FilterBank<f64, 3>>()
    );
    let q_old = strut_kf::models::paper_q::<f64>(1e-3, 0.09).unwrap();
    let q_new = strut_kf::filter::models::paper_q::<f64>(1e-3, 0.09).unwrap();
    assert_eq!(q_old, q_new);
}
