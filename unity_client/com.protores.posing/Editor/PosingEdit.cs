#nullable enable
using System;
using UnityEditor;

namespace ProtoRes.Posing.Editor
{
    /// <summary>
    /// One recorded edit of a rig or a pin target: closes a group still settling from an earlier
    /// interaction, records the object for Undo, and on dispose records its prefab-instance
    /// modifications (Unity's rule after <c>Undo.RecordObject</c> on a prefab instance, else the
    /// change is lost on the next prefab import). <c>using (PosingEdit.Of(rig, "…")) { change }</c>.
    /// </summary>
    public readonly struct PosingEdit : IDisposable
    {
        private readonly UnityEngine.Object _target;

        private PosingEdit(UnityEngine.Object target) => _target = target;

        /// <summary>Starts an edit of <paramref name="target"/> named <paramref name="name"/> in the undo history.</summary>
        public static PosingEdit Of(UnityEngine.Object target, string name)
        {
            PosingEditorSolver.CloseSettlingGroup();
            Undo.RecordObject(target, name);
            return new PosingEdit(target);
        }

        /// <summary>Records the prefab-instance modifications of the edited object.</summary>
        public void Dispose()
        {
            if (_target != null)
                PrefabUtility.RecordPrefabInstancePropertyModifications(_target);
        }
    }
}
