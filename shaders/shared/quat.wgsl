// Quaternions stored as (x, y, z, w), shared by `integrate` and `clumps`. Rust twin: nalgebra's UnitQuaternion.

// Hamilton product a * b.
fn quat_mul(a: vec4<real>, b: vec4<real>) -> vec4<real> {
    return vec4<real>(
        a.w * b.xyz + b.w * a.xyz + cross(a.xyz, b.xyz),
        a.w * b.w - dot(a.xyz, b.xyz),
    );
}

// q v q^-1 for a unit quaternion q.
fn quat_rotate(q: vec4<real>, v: vec3<real>) -> vec3<real> {
    let t = 2.0 * cross(q.xyz, v);
    return v + q.w * t + cross(q.xyz, t);
}

// exp(rot / 2): the turn by the rotation vector `rot` (angle |rot|). A step's turn is small: below a half angle of
// 0.05 rad the sine and cosine are their Taylor series to h^9 and h^8 (error below 1e-19, in either precision);
// larger turns use `sin_cos`.
fn quat_turn(rot: vec3<real>) -> vec4<real> {
    let angle = length(rot);
    if (angle <= 0.0) {
        return vec4<real>(0.0, 0.0, 0.0, 1.0);
    }
    let h = 0.5 * angle;
    var sc = vec2<real>(0.0);
    if (h < 0.05) {
        let h2 = h * h;
        sc = vec2<real>(
            h * (1.0 - h2 / 6.0 * (1.0 - h2 / 20.0 * (1.0 - h2 / 42.0 * (1.0 - h2 / 72.0)))),
            1.0 - h2 / 2.0 * (1.0 - h2 / 12.0 * (1.0 - h2 / 30.0 * (1.0 - h2 / 56.0))),
        );
    } else {
        sc = sin_cos(h);
    }
    return vec4<real>(rot / angle * sc.x, sc.y);
}
